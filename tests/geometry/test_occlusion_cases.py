"""The 9-ray occlusion test on hand-made scenes with the default camera and layout.

Target ids: 0..N-1 labels, N..2N-1 objects, -1 nothing. Grid ray r = row * 3 + column with rows from the
panel's bottom (-h/2) to its top (+h/2) and columns from left to right, so ray 4 is the panel's centre.
"""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.geometry.camera import Camera
from rllabel.geometry.occlusion import SceneState, covered_by_others, distinct_count, first_hits
from rllabel.scene.layout import Layout

LAY = Layout()
CAM_POS = np.array([0.0, -12.0, 11.0])
CENTRE = 4


def _state(labels, objects, present=None):
    labels = np.asarray(labels, float)
    objects = np.asarray(objects, float)
    if labels.ndim == 2:
        labels, objects = labels[None], objects[None]
    present = np.ones(objects.shape[:2], bool) if present is None else np.asarray(present, bool).reshape(objects.shape[:2])
    return SceneState(label_pos=labels, object_pos=objects, present=present)


def _hits(state):
    return first_hits(Camera.default(state.present.shape[0]), state, LAY, with_own=True)


def _above(xy, dx=0.0, dy=0.0):
    """A label at offset (dx, dy) from the point above ground position ``xy``."""
    return [xy[0] + dx, xy[1] + dy, LAY.label_height]


# Two labels at the same x and height, the second 0.3 m further from the camera: on screen the back one sits
# a little higher (the camera looks 45 degrees down), behind the front one's centre and top middle.
FRONT_BACK_OBJECTS = [[0.0, 0.0], [0.0, 0.3]]
FRONT_BACK_LABELS = [_above(FRONT_BACK_OBJECTS[0]), _above(FRONT_BACK_OBJECTS[1])]


def test_front_label_rays_hit_the_back_label():
    primary, own = _hits(_state(FRONT_BACK_LABELS, FRONT_BACK_OBJECTS))
    front, back = primary[0, 0], primary[0, 1]
    assert front[CENTRE] == 1
    assert set(front.tolist()) == {1, -1}
    assert (back == -1).all()  # a deeper label never hits a nearer one
    np.testing.assert_array_equal(own, primary)  # neither label's own object is behind it
    assert covered_by_others(primary, 2).tolist() == [[False, True]]
    assert distinct_count(primary).tolist() == [[1, 0]]
    assert distinct_count(primary, 0, 2).tolist() == [[1, 0]]  # OCC_labels
    assert distinct_count(primary, 2, 4).tolist() == [[0, 0]]  # OCC_objects


def test_front_back_is_independent_of_order_and_batch():
    labels = np.array([FRONT_BACK_LABELS, FRONT_BACK_LABELS[::-1]])
    objects = np.array([FRONT_BACK_OBJECTS, FRONT_BACK_OBJECTS[::-1]])
    primary, _ = _hits(_state(labels, objects))
    assert primary[0, 0, CENTRE] == 1 and (primary[0, 1] == -1).all()
    assert primary[1, 1, CENTRE] == 0 and (primary[1, 0] == -1).all()
    assert covered_by_others(primary, 2).tolist() == [[False, True], [True, False]]


def test_absent_label_neither_hides_nor_is_hidden():
    primary, own = _hits(_state(FRONT_BACK_LABELS, FRONT_BACK_OBJECTS, [True, False]))
    assert (primary == -1).all() and (own == -1).all()
    assert not covered_by_others(primary, 2).any()


def test_exactly_behind_along_the_line_of_sight():
    """A label on the front one's line of sight, further away: only the front centre ray certainly hits it
    (the back panel looks smaller), and it is hit first even though an object lies behind both."""
    front = np.array(_above((0.0, 0.0)))
    back = front + 0.5 * (front - CAM_POS) / np.linalg.norm(front - CAM_POS)
    primary, _ = _hits(_state([front, back], [[0.0, 0.0], back[:2]]))
    assert primary[0, 0, CENTRE] == 1
    assert covered_by_others(primary, 2).tolist() == [[False, True]]


def test_lone_label_hits_nothing():
    for offset in [(0.0, 0.0), (1.2, 1.2), (-1.2, 0.0), (0.0, 1.2), (0.7, -0.3)]:
        primary, own = _hits(_state([_above((1.0, 2.0), *offset)], [[1.0, 2.0]]))
        assert (primary == -1).all(), offset
        assert (own == -1).all(), offset  # within the square a label never hides its own object's collider


def test_label_far_to_the_side_hits_nothing():
    objects = [[0.0, 0.0], [8.0, 0.0]]
    primary, own = _hits(_state([_above(objects[0]), _above(objects[1])], objects))
    assert (primary == -1).all() and (own == -1).all()
    assert not covered_by_others(primary, 2).any()


def test_label_in_front_of_an_other_object_hits_it():
    """A label pulled towards the camera in front of a neighbour's collider sees that object (id N + j)."""
    obj = np.array([0.0, 0.0, LAY.collider_center_z])
    # The point at label height on the line from the camera to object 1's centre.
    t = (LAY.label_height - CAM_POS[2]) / (obj[2] - CAM_POS[2])
    lab = CAM_POS + t * (obj - CAM_POS)
    objects = [[lab[0] + 0.0, lab[1] - 1.0], [0.0, 0.0]]  # label 0's own object well in front
    labels = [lab, _above(objects[1], 1.2, 1.2)]
    primary, own = _hits(_state(labels, objects))
    assert primary[0, 0, CENTRE] == 2 + 1
    np.testing.assert_array_equal(primary, own)
    assert distinct_count(primary, 2, 4).tolist() == [[1, 0]]
    assert not covered_by_others(primary, 2).any()  # objects are not labels


def test_own_object_never_counted_by_primary_reading():
    """The label on the line of sight to its own object's centre (further from it than the 1.2 m square
    allows, which the geometry does not care about): only the with-own reading sees the object; the primary
    reading looks past it and finds the object behind."""
    obj0 = np.array([0.0, 0.0, LAY.collider_center_z])
    t = (LAY.label_height - CAM_POS[2]) / (obj0[2] - CAM_POS[2])
    lab0 = CAM_POS + t * (obj0 - CAM_POS)
    # Object 1 just behind object 0 along that line of sight: the centre ray leaves collider 0 at y = 0.2
    # (z ~ 0.33) and enters collider 1 (y from 0.25) at z ~ 0.28.
    objects = [[0.0, 0.0], [0.0, 0.45]]
    labels = [lab0, _above(objects[1], 1.2, 1.2)]
    primary, own = _hits(_state(labels, objects))
    n = 2
    assert own[0, 0, CENTRE] == n + 0
    assert primary[0, 0, CENTRE] == n + 1
    assert (primary[0, 0] != n + 0).all()
    # Alone, the label hides only its own object: nothing for the primary reading.
    primary, own = _hits(_state([lab0], [[0.0, 0.0]]))
    assert (primary == -1).all()
    assert own[0, 0, CENTRE] == 1 and set(own[0, 0].tolist()) <= {1, -1}
    assert distinct_count(primary).tolist() == [[0]] and distinct_count(own).tolist() == [[1]]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_own_object_never_in_primary_on_random_scenes(seed):
    rng = np.random.default_rng(seed)
    b, n = 8, 15
    objects = rng.uniform([-5.0, -4.0], [5.0, 4.0], (b, n, 2))
    offsets = rng.uniform(-LAY.square_half, LAY.square_half, (b, n, 2))
    offsets[:, : n // 2, 1] = -LAY.square_half  # pull some towards the camera
    labels = np.concatenate([objects + offsets, np.full((b, n, 1), LAY.label_height)], -1)
    present = rng.uniform(size=(b, n)) < 0.9
    primary, own = _hits(_state(labels, objects, present))
    own_ids = (n + np.arange(n))[None, :, None]
    assert not (primary == own_ids).any()
    # Apart from the own object, the two readings agree wherever the own object was not the first hit.
    not_own_first = own != own_ids
    np.testing.assert_array_equal(primary[not_own_first], own[not_own_first])
    # Absent labels see nothing and are seen by nobody.
    assert (primary[~present] == -1).all()
    absent_ids = np.where(~present)
    for e, j in zip(*absent_ids):
        assert not (primary[e] == j).any() and not (primary[e] == n + j).any()
