"""The shipped policies load safely, are direct policies that export and run in the AR runtime, and hold
their measured place against the yardsticks on the real test scenes.

Both ``policies/nba.pt`` and ``policies/stu.pt`` are direct policies trained by ``rllabel train`` (no force
baseline inside them). On the six NBA test scenes, scored by the same harness as the README's Table 2, the
NBA one must have fewer occlusions and fewer leader crossings than both the tuned force baseline and the
authors' trained policy, and less extra distance than the authors' policy. The STU one must have fewer
occlusions and fewer crossings than both; it does not yet have less extra distance than the authors' policy
(README, "Where it stands"), so that is not pinned. Each must export to ONNX and run in the AR runtime as it
runs in the environment.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import torch

from rllabel.data import load_dataset
from rllabel.envs import config_for
from rllabel.evaluation.harness import evaluate, parse_methods
from tests.conftest import require_real_data

POLICIES = Path(__file__).resolve().parents[2] / "policies"
DATA_FOLDER = {"nba": "nba", "stu": "ucy"}  # the data folder each shipped policy's scenes are read from


def _fewer_occlusions_and_crossings(rl: dict, **yardsticks: dict) -> None:
    for name, other in yardsticks.items():
        assert rl["OCC"] < other["OCC"] and rl["INT"] < other["INT"], (
            f"rl OCC/INT {rl['OCC']:.4f}/{rl['INT']:.4f} vs {name} {other['OCC']:.4f}/{other['INT']:.4f}")


@pytest.mark.parametrize("name", ["nba", "stu"])
def test_shipped_policy_loads_with_weights_only(name):
    path = POLICIES / f"{name}.pt"
    if not path.is_file():
        pytest.skip(f"{path} not shipped yet")
    state = torch.load(path, map_location="cpu", weights_only=True)
    assert state["format"] == "rllabel-policy-1" and state["dataset"] == name
    assert path.stat().st_size < 5 * 2**20


def test_shipped_nba_policy_beats_force_and_the_authors_policy_on_the_test_scenes():
    require_real_data("nba")
    require_real_data("authors_models")
    ds = load_dataset("nba")
    methods = parse_methods(f"no,force-published,force,authors,rl={POLICIES / 'nba.pt'}")
    scores = evaluate(ds, "test", methods, log=lambda *a, **k: None)["methods"]
    rl, force, authors = scores["rl"], scores["force"], scores["authors"]
    assert rl["OCC"] < 0.5 * scores["no"]["OCC"]
    assert rl["INT"] < 0.5 * scores["force-published"]["INT"]
    _fewer_occlusions_and_crossings(rl, force=force, authors=authors)
    assert rl["DIST_m"] < authors["DIST_m"], f"rl DIST {rl['DIST_m']:.2f} m vs authors {authors['DIST_m']:.2f} m"


def test_shipped_stu_policy_has_fewer_occlusions_and_crossings_than_force_and_the_authors_policy():
    require_real_data(DATA_FOLDER["stu"])
    require_real_data("authors_models")
    ds = load_dataset("stu")
    methods = parse_methods(f"force,authors,rl={POLICIES / 'stu.pt'}")
    scores = evaluate(ds, "test", methods, log=lambda *a, **k: None)["methods"]
    rl, force, authors = scores["rl"], scores["force"], scores["authors"]
    _fewer_occlusions_and_crossings(rl, force=force, authors=authors)


@pytest.mark.parametrize("name", ["nba", "stu"])
def test_shipped_policy_exports_and_runs_in_the_runtime(tmp_path, name):
    """``rllabel export`` of the shipped file, then ``LabelPlacer`` replays 5 s of scene 0 within 1 mm
    of the environment (the observation it was trained with, overlap feature included, travels in the file)."""
    require_real_data(DATA_FOLDER[name])
    from rllabel.envs.factory import make_world
    from rllabel.evaluation.rollout import record
    from rllabel.export import export_onnx
    from rllabel.models.policy import load_policy
    from rllabel.runtime import LabelPlacer
    from tests.runtime.runtime_helpers import replay

    ds = load_dataset(name)
    policy = load_policy(POLICIES / f"{name}.pt", config_for(ds))
    assert "residual_force" not in policy.env_overrides, f"the shipped {name} policy must be a direct policy"
    cfg = replace(config_for(ds), **policy.env_overrides)
    scene = ds.scenes[0]
    short = replace(scene, positions=scene.positions[:125], present=scene.present[:125])
    world = make_world([short], ds.kind, cfg)
    rec = record(world, policy)
    export_onnx(POLICIES / f"{name}.pt", tmp_path / f"{name}.onnx")  # refuses a file that disagrees with torch
    placer = LabelPlacer(tmp_path / f"{name}.onnx")
    assert placer.config.observation == cfg.observation
    assert replay(placer, world, rec) <= 1e-3


@pytest.mark.parametrize("name", ["nba", "stu"])
def test_shipped_onnx_is_the_export_of_its_pt(name):
    """``policies/<name>.onnx`` is what ``rllabel export`` writes for ``<name>.pt`` today: the same actions
    (onnxruntime vs the torch actor within the export's tolerance) and the same task settings, so a torch-free
    app can use the shipped file without exporting. After retraining, regenerate it with ``rllabel export
    --checkpoint policies/<name>.pt --out policies/<name>.onnx``."""
    import onnxruntime as ort

    from rllabel.export import PARITY_TOL, env_config_for_checkpoint, export_metadata, parity_check
    from rllabel.models.policy import actor_from_state, load_checkpoint

    pt, onnx_file = POLICIES / f"{name}.pt", POLICIES / f"{name}.onnx"
    assert onnx_file.is_file(), f"{onnx_file} is not shipped (rllabel export --checkpoint {pt} --out {onnx_file})"
    state = load_checkpoint(pt)
    actor, dims, model_cfg = actor_from_state(state, pt)
    actor.eval()
    diff = parity_check(actor, onnx_file, dims)
    assert diff <= PARITY_TOL, f"{onnx_file} disagrees with {pt} by {diff:.3g}: re-export it"
    meta = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"]).get_modelmeta().custom_metadata_map
    assert meta == export_metadata(dims, model_cfg, state["dataset"], env_config_for_checkpoint(state), pt)
