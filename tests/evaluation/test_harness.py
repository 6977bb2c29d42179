"""``rllabel eval``: the files it promises to write, a turned head, and clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rllabel.cli import main
from rllabel.data.registry import Dataset
from rllabel.errors import RLLabelError
from rllabel.evaluation.harness import evaluate, parse_methods
from tests.conftest import line_scene


def _dataset() -> Dataset:
    scenes = [line_scene(4, frames=51, spacing=0.7), line_scene(4, frames=51, spacing=1.0, seed=1)]
    return Dataset("tiny-court", "court", scenes, {"train": [], "val": [], "test": [0, 1]}, synthetic=True)


def test_eval_writes_the_contract_files(tmp_path):
    out = tmp_path / "ev"
    res = evaluate(_dataset(), "test", parse_methods("no,force"), str(out), log=lambda *_: None)
    meta = json.loads((out / "metrics.json").read_text())
    assert meta["scenes"] == [0, 1] and set(meta["methods"]) == {"no", "force"}
    for key in ("OCC", "OCC_labels", "OCC_objects", "OCC_own", "INT", "DIST_m", "DIST_pct", "OCC_ci95"):
        assert key in meta["methods"]["force"]
    assert (out / "per_scene.csv").read_text().count("\n") == 1 + 2 * 2
    with np.load(out / "rollouts" / "force" / "1.npz") as z:
        assert z["offsets"].shape == z["object_pos"].shape
    assert res["methods"]["no"]["OCC"] > res["methods"]["force"]["OCC"]


def test_a_turned_head_changes_the_camera_not_what_fixed_labels_occlude(tmp_path):
    """Turning the head about the eye rotates every ray and leader line alike: with labels that do not
    react (no management) OCC and INT are unchanged, while the recorded camera is turned."""
    ds = _dataset()
    straight = evaluate(ds, "test", parse_methods("no"), str(tmp_path / "a"), log=lambda *_: None)
    turned = evaluate(ds, "test", parse_methods("no"), str(tmp_path / "b"), log=lambda *_: None, yaw=15.0)
    for key in ("OCC", "INT"):
        assert turned["methods"]["no"][key] == pytest.approx(straight["methods"]["no"][key], abs=1e-9)
    with np.load(tmp_path / "a" / "rollouts" / "no" / "0.npz") as a, np.load(tmp_path / "b" / "rollouts" / "no" / "0.npz") as b:
        assert np.allclose(a["cam_pos"], b["cam_pos"]) and not np.allclose(a["cam_rot"], b["cam_rot"])


def test_bad_method_names():
    for spec, message in [("no,teleport", "unknown method"), ("no,no", "unique"), ("", "no methods")]:
        with pytest.raises(RLLabelError, match=message):
            parse_methods(spec)


def test_cli_unknown_split_scene_data(capsys, tmp_path):
    assert main(["eval", "--dataset", str(tmp_path / "missing.csv"), "--methods", "no"]) == 2
    assert capsys.readouterr().err.strip().startswith("rllabel: error:")
