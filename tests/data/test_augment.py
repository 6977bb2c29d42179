"""Training-scene augmentation: mirrored and time-reversed copies join the train split only."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rllabel.data import load_dataset
from rllabel.data.augment import augment_train_split, mirrored, reversed_in_time
from rllabel.errors import RLLabelError
from rllabel.evaluation.rollout import make_world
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
    from rllabel.training import ppo
    from tests.training.test_train import _tiny, crowd

    built = []
    make_env = ppo.make_env

    def recording_make_env(dataset, split, **kw):
        built.append((split, len(ppo.split_indices(dataset, split))))
        return make_env(dataset, split, **kw)

    monkeypatch.setattr(ppo, "make_env", recording_make_env)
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
