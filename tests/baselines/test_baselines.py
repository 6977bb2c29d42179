"""Baseline behaviour on small hand-made scenes, through the same world and MuJoCo joints as every method."""

from __future__ import annotations

import numpy as np

from rllabel.baselines.force import TUNED, ForceBaseline, ForceWeights
from rllabel.baselines.force_published import ForcePublished, bearing_deg
from rllabel.baselines.no_management import NoManagement
from rllabel.data.trajectories import Trajectories
from rllabel.envs.config import env_config
from rllabel.evaluation.quick import run_quick
from rllabel.envs.factory import make_world
from rllabel.evaluation.rollout import record

CFG = env_config("nba")


def two_converging(frames: int = 126):
    """Two objects walking towards each other along x: their labels collide around the middle."""
    t = np.arange(frames) * 0.04
    pos = np.zeros((frames, 2, 2))
    pos[:, 0, 0] = -3.0 + 1.2 * t
    pos[:, 1, 0] = 3.0 - 1.2 * t
    pos[:, :, 1] = 2.0
    return Trajectories(pos, np.ones((frames, 2), bool), 0.04, ("a", "b"))


def lone(frames: int = 76):
    pos = np.zeros((frames, 1, 2))
    pos[:, 0, 0] = np.linspace(-1, 1, frames)
    return Trajectories(pos, np.ones((frames, 1), bool), 0.04, ("solo",))


def test_no_management_keeps_labels_on_their_anchors():
    rec = record(make_world([two_converging()], "court", CFG), NoManagement())
    assert np.all(rec.offsets == 0.0)


def test_force_separates_two_labels_about_to_collide():
    scene = two_converging()
    base = run_quick(make_world([scene], "court", CFG), NoManagement(), [0])
    for policy in (ForceBaseline(CFG, TUNED["nba"]), ForcePublished(CFG.layout)):
        rec = record(make_world([scene], "court", CFG), policy)
        # Half a second before the objects meet, the labels are already further apart than their objects.
        obj = rec.object_pos[0]
        k = int(np.argmin(np.linalg.norm(obj[:, 0] - obj[:, 1], axis=-1))) - 25
        lab = obj + rec.offsets[0]
        assert np.linalg.norm(lab[k, 0] - lab[k, 1]) > np.linalg.norm(obj[k, 0] - obj[k, 1]) + 0.3, policy.name
        m = run_quick(make_world([scene], "court", CFG), policy, [0])
        assert m["OCC"][0] <= 0.6 * base["OCC"][0], (policy.name, m["OCC"][0], base["OCC"][0])


def test_a_label_with_no_neighbours_stays_put():
    for policy in (ForceBaseline(CFG, TUNED["nba"]), NoManagement()):
        rec = record(make_world([lone()], "court", CFG), policy)
        assert np.abs(rec.offsets).max() < 0.05, policy.name


def test_force_published_moves_at_most_0_2_m_per_frame_within_its_square():
    rec = record(make_world([two_converging()], "court", CFG), ForcePublished(CFG.layout))
    world_lab = rec.object_pos[0] + rec.offsets[0]
    step = np.linalg.norm(np.diff(world_lab, axis=0), axis=-1)
    assert step.max() <= 0.2 + 1e-9
    assert np.abs(rec.offsets).max() <= 1.3 + 1e-9


def test_force_respects_the_label_square_and_speed_cap():
    rec = record(make_world([two_converging()], "court", CFG), ForceBaseline(CFG, ForceWeights(gain=50.0, max_speed=4.0)))
    assert np.abs(rec.offsets).max() <= CFG.layout.square_half + 1e-9
    assert np.abs(rec.rel_vel).max() <= CFG.layout.speed_cap + 1e-9


def test_bearing_formula_as_published():
    # Mostly horizontal: tanh of the slope, in degrees; opposite quadrant adds 180.
    assert np.isclose(bearing_deg(np.array(1.0), np.array(0.5)), np.degrees(np.tanh(0.5)))
    assert np.isclose(bearing_deg(np.array(-1.0), np.array(0.5)), np.degrees(np.tanh(-0.5)) + 180)
    # Mostly vertical: 90 - tanh(dx/dy) degrees.
    assert np.isclose(bearing_deg(np.array(0.5), np.array(1.0)), 90 - np.degrees(np.tanh(0.5)))
    # The intended atan version is exact.
    assert np.isclose(bearing_deg(np.array(1.0), np.array(1.0), np.arctan), 45.0)


def test_vectorised_weights_match_scalar_weights():
    scene = two_converging()
    a = run_quick(make_world([scene, scene], "court", CFG), ForceBaseline(CFG, ForceWeights(
        label_repulsion=np.array([4.0, 1.0]), gain=np.array([2.0, 5.0]))), [0, 1])
    b = run_quick(make_world([scene], "court", CFG), ForceBaseline(CFG, ForceWeights(label_repulsion=1.0, gain=5.0)), [0])
    assert np.isclose(a["OCC"][1], b["OCC"][0]) and np.isclose(a["DIST_m"][1], b["DIST_m"][0])


def test_force_tuner_scores_each_setting_with_the_objective():
    """``python -m rllabel.baselines.tune_force``'s search on a small synthetic set: every setting gets the
    pooled objective OCC + INT + 0.01 DIST, and the best is the minimum."""
    from rllabel.baselines.tune_force import tune
    from rllabel.data import load_dataset
    from rllabel.geometry.metrics import objective

    ds = load_dataset("synthetic-court")
    record_ = tune(ds, num_settings=2, per_batch=3, log=lambda *_: None)
    assert len(record_["results"]) == 3  # the default weights and two samples
    for r in record_["results"]:
        assert r["objective"] == objective(r["OCC"], r["INT"], r["DIST_m"])
    assert record_["best"]["objective"] == min(r["objective"] for r in record_["results"])
