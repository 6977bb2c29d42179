"""Training-scene augmentation: mirrored and time-reversed copies join the train split only."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rllabel.data import load_dataset
from rllabel.data.augment import augment_train_split, mirrored, reversed_in_time
from rllabel.errors import RLLabelError
from rllabel.envs.factory import make_world
from rllabel.envs.config import env_config


def test_mirror_reflects_x_and_reverse_plays_backwards():
    traj = load_dataset("stu").scenes[0]
    assert (traj.present != traj.present[0]).any()  # pedestrians enter and leave within the scene
    before = traj.positions.copy()
    m = mirrored(traj)
    np.testing.assert_array_equal(m.positions[..., 0], -traj.positions[..., 0])
    np.testing.assert_array_equal(m.positions[..., 1], traj.positions[..., 1])
    np.testing.assert_array_equal(m.present, traj.present)
    r = reversed_in_time(traj)
    np.testing.assert_array_equal(r.positions[0], traj.positions[-1])
    np.testing.assert_array_equal(r.present[::-1], traj.present)
    np.testing.assert_array_equal(reversed_in_time(r).positions, traj.positions)
    np.testing.assert_array_equal(traj.positions, before)  # the cached original was not written to
    for copy in (m, r):  # copies are read-only like the cached scenes, and share no array with them
        assert not copy.positions.flags.writeable and not copy.present.flags.writeable
        assert not np.shares_memory(copy.present, traj.present)


def test_augmented_train_split_grows_and_other_splits_stay():
    ds = load_dataset("nba")
    aug = augment_train_split(ds, ("mirror", "reverse"))
    assert len(aug.splits["train"]) == 4 * len(ds.splits["train"])
    for split in ("val", "test"):
        assert aug.splits[split] == ds.splits[split]
        assert all(aug.scenes[i] is ds.scenes[i] for i in ds.splits[split])
    first_train = ds.scenes[ds.splits["train"][0]]
    copies = [aug.scenes[i] for i in aug.splits["train"][len(ds.splits["train"]):]]
    assert sum(c.meta.get("mirrored", False) and c.meta.get("reversed", False) for c in copies) == len(ds.splits["train"])
    np.testing.assert_array_equal(copies[0].positions[..., 0], -first_train.positions[..., 0])
    assert [c.meta["augmented_from"] for c in copies] == list(ds.splits["train"]) * 3
    assert augment_train_split(ds, ()) is ds


def test_a_mirrored_scene_is_mirrored_on_screen():
    """The camera sits on x = 0: the mirror image of a scene is its mirror image on the screen."""
    traj = load_dataset("nba").scenes[0]
    cfg = env_config("nba")
    worlds = [make_world([t], "court", cfg) for t in (traj, mirrored(traj))]
    for w in worlds:
        w.reset(scene_ids=np.arange(1))
    u = [w.obs.self_features[0, :, 0] for w in worlds]  # each label's screen u (first entry of its self vector)
    present = worlds[0].obs.agent_mask[0]
    assert present.any()
    np.testing.assert_allclose(u[0][present] + u[1][present], 1.0, atol=1e-6)


def test_unknown_augmentation_is_a_clear_error():
    with pytest.raises(RLLabelError, match="unknown augmentation 'flip'"):
        augment_train_split(load_dataset("nba"), ("flip",))


def test_training_with_augmentation_trains_on_the_copies_and_resumes_only_with_them(tmp_path, monkeypatch):
    from rllabel.training import ppo, task
    from tests.training.test_train import _tiny, crowd

    built = []
    make_env = task.make_env

    def recording_make_env(dataset, split, **kw):
        built.append((split, len(task.split_indices(dataset, split))))
        return make_env(dataset, split, **kw)

    monkeypatch.setattr(task, "make_env", recording_make_env)
    ds = crowd()
    cfg = _tiny(augment=("mirror",))
    first = ppo.train(ds, cfg, tmp_path, progress=False, tensorboard=False)
    assert ("train", 2 * len(ds.splits["train"])) in built
    assert json.loads((tmp_path / "config.json").read_text())["train"]["augment"] == ["mirror"]
    with pytest.raises(RLLabelError, match="augmentation"):
        ppo.train(ds, _tiny(total_steps=first["steps"] * 2), tmp_path, resume=True, progress=False, tensorboard=False)
    more = ppo.train(ds, _tiny(augment=("mirror",), total_steps=first["steps"] * 2), tmp_path, resume=True,
                     progress=False, tensorboard=False)
    assert more["steps"] > first["steps"]


def test_the_rest_of_the_nba_quarter_adds_train_scenes_that_share_no_frame_with_a_paper_scene():
    """--extra-train nba-quarter: clean 15 s windows of the quarter outside the paper's 26 scenes, train only."""
    from rllabel.data import nba
    from rllabel.data.augment import add_extra_train, training_scenes
    from tests.conftest import require_real_data

    require_real_data("nba/cle_at_gsw_2015-12-25_q1")
    ds = load_dataset("nba")
    more = add_extra_train(ds, "nba-quarter")
    extra = [more.scenes[i] for i in more.splits["train"][len(ds.splits["train"]):]]
    assert len(extra) == 12
    paper = np.array(nba.PAPER_SCENE_POS_DATA_ROWS)
    for scene in extra:
        start = scene.meta["pos_data_start_row"]
        assert np.all((start + 376 <= paper) | (paper + 376 <= start))  # no frame in common with any paper scene
        assert scene.positions.shape == (376, 10, 2) and scene.present.all()  # the ten players on court
    for split in ("val", "test"):
        assert more.splits[split] == ds.splits[split]
    # The paper's scenes are windows of the same files in the same frame: scene 0 is rows 26-401 of pos_data.
    rec = nba.load_sportvu_player_csvs(require_real_data() / "nba" / "cle_at_gsw_2015-12-25_q1")
    window = rec.positions[26:26 + 376][:, rec.present[26:26 + 376].all(0)]
    gap = np.linalg.norm(ds.scenes[0].positions[:, :, None] - window[:, None], axis=-1).min(-1)
    assert gap.max() < 1e-6
    # Augmentation applies to the extra scenes too.
    assert len(training_scenes(ds, "nba-quarter", ("mirror",)).splits["train"]) == 2 * (16 + 12)
    with pytest.raises(RLLabelError, match="nba data set"):
        add_extra_train(load_dataset("stu"), "nba-quarter")
    with pytest.raises(RLLabelError, match="stu data set"):
        add_extra_train(ds, "stu-uni")
    with pytest.raises(RLLabelError, match="unknown extra train scenes"):
        add_extra_train(ds, "nba-season")


def test_the_rest_of_uni_examples_adds_stu_train_scenes_that_share_no_frame_with_test_scene_25():
    """--extra-train stu-uni: back-to-back 15 s windows of scene 25's recording outside scene 25, train only."""
    from rllabel.data.augment import add_extra_train
    from tests.conftest import require_real_data

    require_real_data("ucy/original_vsp")
    ds = load_dataset("stu")
    more = add_extra_train(ds, "stu-uni")
    extra = [more.scenes[i] for i in more.splits["train"][len(ds.splits["train"]):]]
    assert len(extra) == 18  # 7,414 frames: 11 windows before scene 25 (frames 4325-4700), 7 after
    test_start = ds.scenes[25].meta["start_frame"]
    assert test_start == 4325
    for scene in extra:
        start = scene.meta["start_frame"]
        assert scene.meta["recording"] == "uni_examples" and scene.positions.shape[0] == 376
        assert start + 376 <= test_start or test_start + 376 <= start
        assert scene.present.any(0).all() and np.isfinite(scene.positions[scene.present]).all()
    starts = [s.meta["start_frame"] for s in extra]
    assert starts == sorted(starts) and all(b - a >= 376 for a, b in zip(starts, starts[1:]))
    for split in ("val", "test"):
        assert more.splits[split] == ds.splits[split]
    assert more.scenes[:26] == ds.scenes
