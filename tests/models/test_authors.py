"""The authors' trained ONNX policies as the ``authors`` method: file-name settings, method syntax, and the
reproduction of the measured per-scene values on NBA test scene 0."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.errors import RLLabelError
from rllabel.evaluation.harness import parse_methods
from rllabel.models.authors import (DEFAULT_MODELS, authors_observation, depth_range, resolve_model, speed_scale,
                                    task_settings)
from tests.conftest import line_scene, require_real_data


def test_file_names_give_the_task_settings():
    assert task_settings("6_NBA_sm_xz1.2_mu3_ms4_sOb_beta1.onnx") == {"square_half": 1.2, "move_unit": 3.0,
                                                                       "speed_cap": 4.0}
    assert task_settings("3_STU_sm_xz1.5_mu1.5_ms4_sOB_beta1.onnx")["move_unit"] == 1.5
    assert task_settings("anything.onnx") == {}


def test_method_syntax():
    assert parse_methods("no,authors") == [("no", "no", None), ("authors", "authors", None)]
    assert parse_methods("authors=x.onnx") == [("authors", "authors", "x.onnx")]
    assert parse_methods("a=authors:x.onnx,b=authors:y.onnx") == [("a", "authors", "x.onnx"), ("b", "authors", "y.onnx")]


def test_unknown_file_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("RLLABEL_DATA", str(tmp_path))
    with pytest.raises(RLLabelError, match="authors_models"):
        resolve_model(None, "nba")


def test_scales_follow_the_authors_code():
    # Court 14 x 7 m seen from (0, 11, -12): near edge 5 m deep, far corner sqrt(678) m away.
    assert depth_range() == pytest.approx(np.sqrt(678.0) - 5.0)
    sc = line_scene(3, speed=1.5)
    s = speed_scale([sc], 4.0)
    assert s[1] == pytest.approx(5.5, abs=0.01) and s[0] < 4.1


def test_observation_layout_on_a_hand_made_state():
    from rllabel.envs.world import SceneView
    from rllabel.geometry.camera import Camera
    from rllabel.scene.layout import Layout

    pos = np.array([[[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]]])
    vel = np.array([[[0.0, 2.0], [0.0, 0.0], [0.0, 0.0]]])
    pres = np.array([[True, True, False]])
    view = SceneView(Camera.default(1), pos, vel, pres, np.zeros((1, 3, 2)), np.zeros((1, 3, 2)), pres)
    own, ent = authors_observation(view, Layout(), np.array([8.0, 8.0]), 20.0)
    assert own.shape == (1, 3, 16) and ent.shape == (1, 3, 15, 11)
    assert np.all(own[0, 2] == 0) and np.all(ent[0, 2] == 0)  # absent: nothing
    assert own[0, 0, 11:14].tolist() == [0.0, 0.0, 1.0]  # the object root is never turned
    assert own[0, 0, 6:8] == pytest.approx([0.0, 2.0 / 8.0])  # label moves with its object
    # Label 0 sees label 1 and object 1 (the absent slot is no entity), the label first: it is nearer on screen.
    types = ent[0, 0, :, 0]
    assert types[:2].tolist() == [0.0, 1.0] and np.all(ent[0, 0, 2:] == 0)
    assert ent[0, 0, 1, 4:7] == pytest.approx([0.0, 0.0, 1.0])  # object 1 at rest: Unity keeps (0, 0, 1)


def test_default_nba_model_reproduces_scene_0():
    """Measured per-scene values (authors_models/PROVENANCE.md): OCC 0.0584, INT 0.0469, DIST 8.07 m."""
    root = require_real_data("authors_models")
    from rllabel.data import load_dataset
    from rllabel.evaluation.harness import evaluate

    assert (root / "authors_models" / DEFAULT_MODELS["nba"]).is_file()
    ds = load_dataset("nba")
    ds.splits = {**ds.splits, "one": [0]}
    res = evaluate(ds, "one", parse_methods("authors"), log=lambda s: None)["methods"]["authors"]
    assert res["OCC"] == pytest.approx(0.0584, rel=0.05)
    assert res["INT"] == pytest.approx(0.0469, rel=0.05)
    assert res["DIST_m"] == pytest.approx(8.07, rel=0.05)
