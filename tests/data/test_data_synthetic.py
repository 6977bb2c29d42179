"""Built-in synthetic scenes: deterministic, the right shape, and statistics near the paper's Table 1."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.data import scene_stats
from rllabel.data.synthetic import synthetic_campus, synthetic_court, synthetic_scene


def test_court_matches_nba_table1():
    scenes = synthetic_court()
    assert len(scenes) == 26
    assert all(sc.positions.shape == (376, 10, 2) and sc.present.all() and sc.dt == 0.04 for sc in scenes)
    st = scene_stats(scenes)
    assert st["avg_max_objects"] == 10
    assert st["avg_speed"] == pytest.approx(1.88, rel=0.05)
    assert st["avg_distance"] == pytest.approx(28.19, rel=0.05)
    pos = np.concatenate([sc.positions.reshape(-1, 2) for sc in scenes])
    assert np.all(np.abs(pos) <= [14.0, 7.5])


def test_campus_matches_stu_table1():
    scenes = synthetic_campus()
    assert len(scenes) == 26 and all(sc.num_frames == 376 for sc in scenes)
    st = scene_stats(scenes)
    assert st["avg_max_objects"] == pytest.approx(20, rel=0.10)
    assert st["avg_speed"] == pytest.approx(1.29, rel=0.10)
    assert st["avg_distance"] == pytest.approx(9.82, rel=0.10)
    sc = scenes[0]
    assert (sc.present.argmax(axis=0) > 0).any() and (~sc.present[-1]).any()  # people enter and leave
    pos = np.concatenate([s.positions[s.present] for s in scenes])
    assert np.all(np.abs(pos) <= [13.5, 7.0])


def test_deterministic_and_seeded():
    a, b = synthetic_court(3, seed=5), synthetic_court(3, seed=5)
    assert all(np.array_equal(x.positions, y.positions) for x, y in zip(a, b))
    assert not np.array_equal(a[0].positions, synthetic_court(3, seed=6)[0].positions)
    # scene k does not depend on how many scenes were asked for
    assert np.array_equal(synthetic_campus(2)[1].positions, synthetic_campus(5)[1].positions)


def test_synthetic_scene_any_size():
    big = synthetic_scene(200, 100, seed=1)
    assert big.positions.shape == (100, 200, 2) and big.present.all()
    assert len(set(big.ids)) == 200
    el = synthetic_scene(12, 376, seed=2, enter_leave=True)
    assert el.present[:, 0].all() and not el.present.all() and el.present.any(axis=0).all()
    assert (el.positions[~el.present] == 0).all()
    one = synthetic_scene(1, 2)
    assert one.num_objects == 1 and one.num_frames == 2
