"""Scene making: the rebuilt STU scenes against Table 1, and the court/campus windowing rules."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.data import load_dataset, scene_stats
from rllabel.data.scenes import (SCENE_FRAMES, court_breaks, court_scenes, greedy_windows, resample, slice_frames,
                                 tile_windows)
from rllabel.data.trajectories import Trajectories


@pytest.fixture(scope="module")
def stu(root):
    ds = load_dataset("stu")
    assert not ds.synthetic, ds.notice
    return ds


def test_stu_has_26_chronological_scenes(stu):
    assert len(stu.scenes) == 26
    assert all(sc.num_frames == SCENE_FRAMES and sc.dt == 0.04 for sc in stu.scenes)
    recordings = [sc.meta["recording"] for sc in stu.scenes]
    assert recordings == ["students003"] * 14 + ["students001"] * 11 + ["uni_examples"]
    starts = [sc.meta["start_frame"] for sc in stu.scenes]
    assert starts[:14] == [k * SCENE_FRAMES for k in range(14)]
    assert starts[14:25] == [k * SCENE_FRAMES for k in range(11)]
    assert [sc.meta["scene"] for sc in stu.scenes] == list(range(26))
    assert all(sc.meta["scale"] == (0.0375, 0.025) for sc in stu.scenes)
    assert starts[25] == 4325 and stu.scenes[25].present.sum(axis=1).max() == 9  # uni_examples' busiest window


def test_stu_table1_within_10_percent(stu):
    st = scene_stats(stu.scenes)
    assert st["scenes"] == 26
    assert st["avg_max_objects"] == pytest.approx(20, rel=0.10)
    assert st["avg_speed"] == pytest.approx(1.29, rel=0.10)
    assert st["avg_distance"] == pytest.approx(9.82, rel=0.10)


def test_stu_objects_enter_and_leave(stu):
    entering = leaving = 0
    for sc in stu.scenes:
        first = sc.present.argmax(axis=0)
        last = SCENE_FRAMES - 1 - sc.present[::-1].argmax(axis=0)
        entering += int((first > 0).sum())
        leaving += int((last < SCENE_FRAMES - 1).sum())
        assert sc.present.any(axis=0).all()  # nobody is listed who never shows up
        assert (sc.positions[~sc.present] == 0).all()
        counts = sc.present.sum(axis=1)
        assert counts.min() < counts.max()  # the number of people changes within every scene
    assert entering > 200 and leaving > 200


def test_stu_scenes_do_not_overlap(stu):
    spans = {}
    for sc in stu.scenes:
        spans.setdefault(sc.meta["recording"], []).append((sc.meta["start_frame"], sc.meta["start_frame"] + 376))
    for rec in spans.values():
        rec.sort()
        assert all(a[1] <= b[0] for a, b in zip(rec, rec[1:]))


def _walk(frames=1000, n=3, speed=1.0):
    t = np.arange(frames) * 0.04
    pos = np.zeros((frames, n, 2))
    pos[:, :, 0] = speed * t[:, None]
    pos[:, :, 1] = np.arange(n)[None]
    return pos


def test_court_rules_exclude_stoppages_teleports_and_lineup_changes():
    frames = 1500
    pos = _walk(frames)
    present = np.ones((frames, 3), bool)
    clock = 720 - np.arange(frames) * 0.04
    clock[500:] += 3.0  # a stoppage seam at the step 499 -> 500
    pos[800:, 1, 0] += 5.0  # a 5 m teleport at the step 799 -> 800 (125 m/s)
    present[1000:, 2] = False  # a substitution at 999 -> 1000
    pos[~present] = 0
    tr = Trajectories(pos, present, 0.04, ("a", "b", "c"), meta={"game_clock": clock})
    assert list(np.flatnonzero(court_breaks(tr))) == [499, 799, 999]
    scenes = court_scenes(tr)
    # 0-375 is clean; 376-751 holds 499, 500-875 holds 799, 800-1175 holds 999; 1000-1375 is clean again
    assert [sc.meta["start_frame"] for sc in scenes] == [0, 1000]
    assert scenes[0].num_objects == 3 and scenes[1].ids == ("a", "b")
    assert all(len(sc.meta["game_clock"]) == 376 for sc in scenes)  # per-frame meta is cut with the window
    assert scenes[1].meta["game_clock"][0] == clock[1000]
    stopped = clock.copy()
    stopped[200:260] = stopped[200]  # a clock that stands still (dead ball in a raw log) also breaks
    tr2 = Trajectories(pos[:600], present[:600], 0.04, ("a", "b", "c"), meta={"game_clock": stopped[:600]})
    assert court_breaks(tr2)[200:259].all()


def test_greedy_windows_is_earliest_first():
    breaks = np.zeros(2000, bool)
    breaks[[100, 700]] = True
    assert greedy_windows(breaks, 376) == [101, 701, 1077, 1453]


def test_campus_tiling_and_resampling():
    pos = _walk(101, n=2)[::10]  # 2.5 Hz, 11 samples over 4 s
    present = np.ones((11, 2), bool)
    present[6:, 1] = False
    tr = Trajectories(np.where(present[..., None], pos, 0), present, 0.4, ("a", "b"))
    fine = resample(tr)
    assert fine.num_frames == 101 and fine.dt == 0.04
    np.testing.assert_allclose(fine.positions[:, 0, 0], np.arange(101) * 0.04, atol=1e-12)
    assert fine.present[:51, 1].all() and not fine.present[51:, 1].any()  # no extrapolation past its last sample
    long = Trajectories(_walk(1000), np.ones((1000, 3), bool), 0.04, ("a", "b", "c"))
    assert [sc.meta["start_frame"] for sc in tile_windows(long)] == [0, 376]
    sl = slice_frames(long, 10, 20)
    assert sl.num_frames == 10 and sl.meta["start_frame"] == 10
