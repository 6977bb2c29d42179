"""Report renders colour what the metrics count: occluding panels and crossing leader lines turn red."""

from __future__ import annotations

import numpy as np

from rllabel.evaluation.render import RolloutRenderer
from rllabel.geometry.camera import Camera
from rllabel.scene.layout import Layout


def _rollout(object_pos, offsets):
    cam = Camera.default(1)
    t = 1
    return {"object_pos": np.asarray(object_pos, float)[None].repeat(t, 0),
            "present": np.ones((t, len(object_pos)), bool),
            "offsets": np.asarray(offsets, float)[None].repeat(t, 0),
            "cam_pos": cam.pos[0], "cam_rot": cam.rot[0], "dt": np.array(0.02)}


def _red_pixels(img):
    r, g, b = img[..., 0].astype(int), img[..., 1].astype(int), img[..., 2].astype(int)
    return int(((r > 150) & (g < 80) & (b < 80)).sum())


def test_an_occluding_pair_is_red_and_the_model_is_restored():
    # Two players one behind the other on the camera's line of sight: the front label covers the back one.
    ro = _rollout([[0.0, 0.0], [0.0, 2.0]], [[0.0, 0.0], [0.0, 0.0]])
    with RolloutRenderer("court", 2, Layout()) as r:
        before = r.model.geom_rgba.copy(), r.model.geom_matid.copy(), r.model.tendon_rgba.copy()
        plain = r.picture(ro, 0, 320, 180)
        marked = r.picture(ro, 0, 320, 180, highlight=True)
        again = r.picture(ro, 0, 320, 180)
        assert np.array_equal(before[0], r.model.geom_rgba) and np.array_equal(before[1], r.model.geom_matid)
        assert np.array_equal(before[2], r.model.tendon_rgba)
    assert _red_pixels(marked) > _red_pixels(plain) + 50
    assert np.array_equal(plain, again)


def test_labels_apart_stay_uncoloured():
    ro = _rollout([[-6.0, 0.0], [6.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]])
    with RolloutRenderer("court", 2, Layout()) as r:
        assert _red_pixels(r.picture(ro, 0, 320, 180, highlight=True)) == _red_pixels(r.picture(ro, 0, 320, 180))
