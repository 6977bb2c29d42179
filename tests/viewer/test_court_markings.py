"""The viewer draws the same court lines as the MJCF scene."""

from __future__ import annotations

import numpy as np

from rllabel.viewer.app import FLOOR, court_markings


def test_markings_outline_the_court_and_lie_on_the_floor():
    segs = court_markings()
    (w, h), (cx, cy), _ = FLOOR["court"]
    xy = segs[..., :2].reshape(-1, 2)
    assert np.allclose(xy.min(0), (cx - w / 2, cy - h / 2)) and np.allclose(xy.max(0), (cx + w / 2, cy + h / 2))
    assert np.all(segs[..., 2] > 0) and np.all(segs[..., 2] < 0.05)
    radii = np.linalg.norm(xy - (cx, cy), axis=1)
    assert np.isclose(radii, 1.83).sum() >= 48  # the centre circle
