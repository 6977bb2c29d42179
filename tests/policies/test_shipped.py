"""The shipped policies load safely, score what their model cards say, are direct policies, and export and run
in the AR runtime as they run in the environment.

Both ``policies/nba.pt`` and ``policies/stu.pt`` are direct policies trained by ``rllabel train`` (no force
baseline inside them). Their test-scene scores are pinned to the model cards' tables as a regression guard:
which file ships is decided on validation scenes, never by a check of the test scenes.
"""

from __future__ import annotations

import re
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


def card_test_scores(name: str) -> tuple[float, float, float]:
    """OCC, INT and DIST (m) that ``policies/<name>.md`` states for the shipped file on the test scenes."""
    card = (POLICIES / f"{name}.md").read_text()
    row = re.search(rf"^\| `rl` = `policies/{name}\.pt` \|([^|]+)\|([^|]+)\|([^|]+)\|", card, re.M)
    assert row, f"policies/{name}.md has no test-table row for policies/{name}.pt"
    return tuple(float(cell.strip().strip("*")) for cell in row.groups())


@pytest.mark.parametrize("name", ["nba", "stu"])
def test_shipped_policy_loads_with_weights_only(name):
    path = POLICIES / f"{name}.pt"
    if not path.is_file():
        pytest.skip(f"{path} not shipped yet")
    state = torch.load(path, map_location="cpu", weights_only=True)
    assert state["format"] == "rllabel-policy-1" and state["dataset"] == name
    assert path.stat().st_size < 5 * 2**20


@pytest.mark.parametrize("name", ["nba", "stu"])
def test_shipped_policy_scores_what_its_model_card_says_on_the_test_scenes(name):
    """A regression guard, never a selection: the shipped file, scored by the harness behind Table 2 on the
    data set's test scenes, gives the OCC, INT and DIST its model card states (to the card's 3 decimals / cm).
    A change to the environment, the metrics or the file that moves a number fails here; which seed ships is
    decided on validation scenes alone (policies/README.md), so this check holds whatever file is chosen once
    its card is written."""
    require_real_data(DATA_FOLDER[name])
    ds = load_dataset(name)
    rl = evaluate(ds, "test", parse_methods(f"rl={POLICIES / f'{name}.pt'}"), log=lambda *a, **k: None)["methods"]["rl"]
    occ, inter, dist = card_test_scores(name)
    measured = (round(rl["OCC"], 3), round(rl["INT"], 3), round(rl["DIST_m"], 2))
    assert measured == (occ, inter, dist), f"policies/{name}.pt scores {measured}, its card says {(occ, inter, dist)}"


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
