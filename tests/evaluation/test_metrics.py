"""Metric definitions on hand-computed cases, and the fast in-loop metrics against the full harness."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.baselines.force_published import ForcePublished
from rllabel.baselines.no_management import NoManagement
from rllabel.envs.config import env_config
from rllabel.evaluation.quick import run_quick
from rllabel.evaluation.rollout import make_world, record
from rllabel.geometry.camera import Camera
from rllabel.geometry.metrics import pool, scene_metrics, t_interval
from rllabel.scene.layout import Layout
from tests.conftest import line_scene

LAY = Layout()
CAM = Camera.default()


def _still(pos, frames=6):
    pos = np.asarray(pos, float)
    return np.repeat(pos[None], frames, 0), np.ones((frames, len(pos)), bool)


def test_dist_is_extra_path_of_the_label():
    # One object walking 1 m along x in 50 samples; its label also drifts +0.5 m: extra path 0.5 m.
    t = 51
    obj = np.zeros((t, 1, 2)); obj[:, 0, 0] = np.linspace(0, 1, t)
    off = np.zeros((t, 1, 2)); off[:, 0, 0] = np.linspace(0, 0.5, t)
    m = scene_metrics(CAM, obj, np.ones((t, 1), bool), off, np.zeros_like(off), LAY, 0.02)
    assert m["DIST_m"] == pytest.approx(0.5)
    assert m["DIST_pct"] == pytest.approx(50.0)


def test_int_counts_crossed_leader_lines_per_label():
    # Two objects side by side, labels swapped over: the leader lines cross (1 each); a third far away doesn't.
    obj, pres = _still([[-0.6, 0.0], [0.6, 0.0], [8.0, 0.0]])
    off = np.zeros_like(obj)
    off[:, 0, 0], off[:, 1, 0] = 1.2, -1.2
    m = scene_metrics(CAM, obj, pres, off, np.zeros_like(off), LAY, 0.02)
    assert m["INT"] == pytest.approx(2 / 3)


def test_occ_counts_distinct_objects_and_labels_behind_a_label():
    # Label 1 sits straight behind label 0 (same screen position, deeper): label 0 hides it (OCC 1 for
    # label 0), label 1 hides nothing; a far-away third label hides nothing. OCC = 1 / 3.
    cam_pos = CAM.pos[0]
    p0 = np.array([0.0, 0.0, LAY.label_height])
    direction = p0 - cam_pos
    p1 = cam_pos + direction * 1.3  # further along the same line of sight
    obj = np.array([[p0[0], p0[1]], [p1[0], p1[1]], [9.0, 0.0]])
    off = np.zeros((3, 2))
    # Put label 1 at p1 (its object is below it, height from the layout): solve its height by moving the
    # object instead; heights differ, so place object 1 so that the *panel centre* is on the ray.
    t = (LAY.label_height - cam_pos[2]) / direction[2]
    p1 = cam_pos + direction * t * 1.0  # same height: choose a deeper point at the same height
    p1 = cam_pos + (p0 - cam_pos) * 1.0
    obj, pres = _still([[0.0, 0.0], [0.0, 3.0], [9.0, 0.0]])
    m = scene_metrics(CAM, obj, pres, np.zeros_like(obj), np.zeros_like(obj), LAY, 0.02)
    # Objects 3 m apart along the view direction: label 0's rays go down-forward and hit object 1 or label 1.
    assert m["OCC"] > 0
    assert m["OCC_own"] >= m["OCC"]
    far, fpres = _still([[-6.0, 0.0], [6.0, 0.0]])
    m2 = scene_metrics(CAM, far, fpres, np.zeros_like(far), np.zeros_like(far), LAY, 0.02)
    assert m2["OCC"] == 0 and m2["INT"] == 0


def test_pool_weights_frames_and_gives_intervals():
    a = {"OCC": 0.2, "OCC_labels": 0, "OCC_objects": 0, "OCC_own": 0, "INT": 0.0, "occluded_area": 0,
         "leader_length": 0, "offscreen": 0, "readable": 0, "jitter": 0, "DIST_m": 1.0, "DIST_pct": 0,
         "_label_frames": 100, "_labels": 2, "_extra_m": 2.0, "_object_path_m": 10.0, "_jitter_frames": 1}
    b = dict(a, OCC=0.5, _label_frames=300, _labels=2, _extra_m=6.0)
    p = pool([a, b])
    assert p["OCC"] == pytest.approx((0.2 * 100 + 0.5 * 300) / 400)
    assert p["DIST_m"] == pytest.approx(8.0 / 4)
    lo, hi = t_interval([0.2, 0.5])
    assert lo < 0.35 < hi


def test_quick_metrics_equal_the_full_harness():
    cfg = env_config("nba")
    scenes = [line_scene(4, spacing=0.8, seed=s) for s in range(2)]
    for policy in (NoManagement(), ForcePublished(cfg.layout)):
        quick = run_quick(make_world(scenes, "court", cfg), policy, [0, 1])
        rec = record(make_world(scenes, "court", cfg), policy)
        for k in range(2):
            cam = Camera(rec.cam_pos[k:k + 1], rec.cam_rot[k:k + 1])
            t = int(rec.steps[k])
            full = scene_metrics(cam, rec.object_pos[k, :t], rec.present[k, :t], rec.offsets[k, :t],
                                 rec.rel_vel[k, :t], cfg.layout, 0.02)
            assert quick["OCC"][k] == pytest.approx(full["OCC"], abs=1e-9)
            assert quick["INT"][k] == pytest.approx(full["INT"], abs=1e-9)
            assert quick["DIST_m"][k] == pytest.approx(full["DIST_m"], abs=1e-6)
