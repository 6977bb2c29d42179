"""UCY loaders on the real spline, ETH/UCY and RL-Label files."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.data.ucy import (RL_LABEL_PIXEL_SCALE, UCY_HOMOGRAPHY_SCALE, load_ethucy_txt, load_rl_label_students_csv,
                              load_vsp)

VSP = {"students001": (415, 4434), "students003": (434, 5405), "uni_examples": (118, 7414)}
ETHUCY = {"students001": (415, 444), "students003": (434, 541), "uni_examples": (118, 742)}


@pytest.mark.parametrize("name", sorted(VSP))
def test_vsp_files(ucy, name):
    tr = load_vsp(ucy / "original_vsp" / f"{name}.vsp")
    splines, frames = VSP[name]
    assert tr.num_objects == splines and tr.num_frames == frames and tr.dt == 0.04
    assert tr.meta["scale"] == RL_LABEL_PIXEL_SCALE
    pos = tr.positions[tr.present]
    # centred pixels of a 720 x 576 frame (annotations reach a little past the edge) at 0.0375 / 0.025 m per pixel
    assert np.abs(pos[:, 0]).max() <= 380 * 0.0375 and np.abs(pos[:, 1]).max() <= 300 * 0.025
    # every pedestrian is present over one contiguous stretch (between its first and last control point)
    runs = (np.diff(tr.present.astype(np.int8), axis=0) == 1).sum(axis=0) + tr.present[0]
    assert (runs == 1).all()


def test_vsp_stops_at_obstacles_and_interpolates(ucy):
    tr = load_vsp(ucy / "original_vsp" / "students003.vsp")
    assert tr.num_objects == 434  # the 7 line and 33 cylinder obstacles that follow are not pedestrians
    # spline 1: control points (70, -35) at frame 0 and (136, -23) at frame 37
    np.testing.assert_allclose(tr.positions[0, 0], [70 * 0.0375, -35 * 0.025])
    np.testing.assert_allclose(tr.positions[37, 0], [136 * 0.0375, -23 * 0.025])
    np.testing.assert_allclose(tr.positions[10, 0], [(70 + 66 * 10 / 37) * 0.0375, (-35 + 12 * 10 / 37) * 0.025])
    assert tr.present[:148, 0].all() and not tr.present[148:, 0].any()


def test_vsp_homography_scale_matches_ethucy(ucy):
    """With the metric scale (plus the homography's offset) the splines reproduce the ETH/UCY metre file."""
    vsp = load_vsp(ucy / "original_vsp" / "students003.vsp", scale=UCY_HOMOGRAPHY_SCALE)
    txt = load_ethucy_txt(ucy / "ethucy_meters" / "students003.txt")
    offset = np.array([7.57676355, 6.87340224])
    frames = np.arange(txt.num_frames) * 10
    both = vsp.present[frames] & txt.present
    err = np.linalg.norm(vsp.positions[frames][both] + offset - txt.positions[both], axis=-1)
    assert both.sum() > 15000 and np.median(err) < 0.1 and err.max() < 0.5


@pytest.mark.parametrize("name", sorted(ETHUCY))
def test_ethucy_files(ucy, name):
    tr = load_ethucy_txt(ucy / "ethucy_meters" / f"{name}.txt")
    peds, frames = ETHUCY[name]
    assert tr.num_objects == peds and tr.num_frames == frames and tr.dt == pytest.approx(0.4)
    pos = tr.positions[tr.present]
    assert pos[:, 0].min() > -1 and pos[:, 0].max() < 16 and pos[:, 1].min() > -1 and pos[:, 1].max() < 15


def test_rl_label_students_csv(ucy):
    tr = load_rl_label_students_csv(ucy / "rl_label_processed" / "student_all.csv")
    assert tr.num_objects == 300 and tr.num_frames == 5401 and tr.dt == 0.04
    assert tr.present.sum() == 87058  # 87,058 lines (wc -l says 87,057: the last has no newline)
    # person 0 starts at t = 0 at spline 1's first control point, in the authors' frame
    np.testing.assert_allclose(tr.positions[0, 0], [70 * 0.0375, -35 * 0.025], atol=1e-3)
    # person 17's rows start at 0.48 s = frame 12, and are consecutive from there
    assert not tr.present[:12, 17].any() and tr.present[12, 17]
    runs = (np.diff(tr.present.astype(np.int8), axis=0) == 1).sum(axis=0) + tr.present[0]
    assert (runs == 1).all()
