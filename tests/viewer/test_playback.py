"""The viewer's data: recorded or live rollouts of one scene, and clear errors for every bad request."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from rllabel.cli import main
from rllabel.data.registry import Dataset
from rllabel.envs import config_for
from rllabel.errors import RLLabelError
from rllabel.evaluation.harness import evaluate, parse_methods
from rllabel.geometry.camera import Camera
from rllabel.geometry.metrics import frame_events, scene_metrics
from rllabel.models.policy import ModelConfig, make_actor, policy_state
from rllabel.viewer import from_eval_dir, run_live
from tests.conftest import enter_leave_scene, line_scene, require_real_data


def _dataset() -> Dataset:
    scenes = [line_scene(4, frames=51, spacing=0.7), enter_leave_scene(frames=51)]
    return Dataset("tiny-court", "court", scenes, {"train": [], "val": [], "test": [0, 1]}, synthetic=True)


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval")
    evaluate(_dataset(), "test", parse_methods("no,force"), str(out), log=lambda *_: None)
    return out


def test_recorded_rollouts_play_with_the_harness_metrics(evaluated):
    pb = from_eval_dir(evaluated, scene=0)
    assert list(pb.methods) == ["no", "force"] and pb.num_frames > 50
    metrics = json.loads((evaluated / "metrics.json").read_text())
    # The viewer's per-frame events add up to the very OCC and INT the harness reported for the scene.
    rows = [r.split(",") for r in (evaluated / "per_scene.csv").read_text().splitlines()]
    head = rows[0]
    for r in rows[1:]:
        if r[1] == "0":
            occ = float(r[head.index("OCC")])
            assert pb.methods[r[0]].metrics["OCC"] == pytest.approx(occ, abs=1e-9)
            s = pb.frame_summary(pb.num_frames - 1)[r[0]]
            assert s["OCC_so_far"] == pytest.approx(occ, abs=1e-9)
            assert s["INT_so_far"] == pytest.approx(float(r[head.index("INT")]), abs=1e-9)
    assert metrics["methods"]["no"]["OCC"] > 0  # labels of the tight line overlap: something to highlight
    assert pb.methods["no"].events["occ"].sum() > 0


def test_frame_events_match_the_metrics_on_real_data():
    from rllabel.data import load_dataset

    require_real_data("nba")
    ds = load_dataset("nba")
    pb = run_live(ds, 0, "no")
    tr = pb.methods["no"]
    cam = Camera(pb.cam_pos[None], pb.cam_rot[None])
    ev = frame_events(cam, pb.object_pos, pb.present, tr.offsets, pb.layout)
    m = scene_metrics(cam, pb.object_pos, pb.present, tr.offsets, np.zeros_like(tr.offsets), pb.layout, pb.layout.physics_dt)
    frames = pb.present.sum()
    assert ev["occ"].sum() / frames == pytest.approx(m["OCC"], abs=1e-12)
    assert ev["int"].sum() / frames == pytest.approx(m["INT"], abs=1e-12)
    assert m["OCC"] > 0.1  # no management on an NBA scene: plenty of occlusions to show
    # Hits are between distinct things: a label never hits itself, a crossing is symmetric.
    m_slots = pb.num_slots
    assert not ev["hits"][:, np.arange(m_slots), np.arange(m_slots)].any()
    assert not ev["hits"][:, np.arange(m_slots), m_slots + np.arange(m_slots)].any()
    assert (ev["crossing"] == np.swapaxes(ev["crossing"], 1, 2)).all()


def test_objects_that_appear_and_vanish(evaluated):
    pb = from_eval_dir(evaluated, scene=1)
    assert not pb.present[:, :3].all() and pb.present.any()
    s = pb.frame_summary(0)
    assert set(s) == {"no", "force"}


@pytest.mark.parametrize("kwargs, message", [
    (dict(scene=7), "scene 7 is not in"),
    (dict(methods="no,nope"), "method 'nope' was not evaluated"),
])
def test_bad_requests_on_recordings(evaluated, kwargs, message):
    with pytest.raises(RLLabelError, match=message):
        from_eval_dir(evaluated, **kwargs)


def test_not_an_evaluation_folder(tmp_path):
    with pytest.raises(RLLabelError, match="not an evaluation folder"):
        from_eval_dir(tmp_path)


def test_truncated_rollout(evaluated, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(evaluated, copy)
    f = copy / "rollouts" / "force" / "0.npz"
    f.write_bytes(f.read_bytes()[:200])
    with pytest.raises(RLLabelError, match="cannot be read as a rollout"):
        from_eval_dir(copy, scene=0)


def test_live_bad_requests(tmp_path):
    ds = _dataset()
    with pytest.raises(RLLabelError, match="scene 9 does not exist"):
        run_live(ds, 9, "no")
    with pytest.raises(RLLabelError, match="unknown method"):
        run_live(ds, 0, "no,teleport")
    with pytest.raises(RLLabelError, match="does not exist"):
        run_live(ds, 0, f"rl={tmp_path / 'missing.pt'}")
    cfg = ModelConfig(embed=16, hidden=32)
    dims = (40, 13, 2)  # not this environment's observation
    torch.save(policy_state(make_actor(*dims, cfg), dims, cfg, "nba"), tmp_path / "other.pt")
    with pytest.raises(RLLabelError, match="expects observations"):
        run_live(ds, 0, f"rl={tmp_path / 'other.pt'}")


def test_cli_reports_bad_requests_in_one_line(evaluated, tmp_path, capsys):
    for argv, message in [
        (["view", "--from", str(evaluated), "--scene", "5"], "scene 5 is not in"),
        (["view", "--from", str(evaluated), "--methods", "rl"], "method 'rl' was not evaluated"),
        (["view", "--from", str(tmp_path / "nowhere")], "not an evaluation folder"),
        (["view", "--dataset", "synthetic-court", "--methods", f"rl={tmp_path / 'x.pt'}"], "does not exist"),
        (["view", "--dataset", "synthetic-court", "--scene", "999"], "scene 999 does not exist"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err[-1].startswith("rllabel: error:") and message in err[-1], err
        assert not any("Traceback" in line for line in err)


def test_live_run_uses_the_policy_settings():
    ds = _dataset()
    cfg = config_for(ds)
    pb = run_live(ds, 0, "no,force")
    assert pb.layout == cfg.layout
    assert np.abs(pb.methods["force"].offsets).max() > 0 and np.abs(pb.methods["no"].offsets).max() == 0
