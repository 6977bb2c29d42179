"""Leader-line crossings on hand-computed cases (screen space, strict intersection only)."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.geometry.camera import Camera
from rllabel.geometry.crossings import crossing_counts, crossing_matrix
from rllabel.scene.layout import Layout


def _counts(lines, present=None):
    """Lines as [(label_xy, object_xy), ...] in one environment -> per-line crossing counts."""
    lab = np.array([[l for l, _ in lines]], float)
    obj = np.array([[o for _, o in lines]], float)
    present = np.ones((1, len(lines)), bool) if present is None else np.array([present])
    return crossing_counts(lab, obj, present)[0]


def test_x_crosses_once_each():
    assert _counts([((0, 1), (1, 0)), ((1, 1), (0, 0))]).tolist() == [1, 1]


def test_crossing_matrix_is_symmetric_with_empty_diagonal():
    lab = np.array([[[0, 1], [1, 1], [0.5, 2]]], float)
    obj = np.array([[[1, 0], [0, 0], [0.5, -1]]], float)
    m = crossing_matrix(lab, obj, np.ones((1, 3), bool))[0]
    assert (m == m.T).all() and not m.diagonal().any()
    # The vertical line through the middle crosses both diagonals, which cross each other.
    assert m.sum(-1).tolist() == [2, 2, 2]


def test_one_line_across_two():
    lines = [((0, 0), (4, 0)), ((1, 1), (1, -1)), ((3, -1), (3, 1)), ((6, 1), (6, -1))]
    assert _counts(lines).tolist() == [2, 1, 1, 0]


@pytest.mark.parametrize("lines", [
    [((0, 1), (0, 0)), ((1, 1), (1, 0))],  # parallel vertical
    [((0, 0), (1, 1)), ((1, 0), (2, 1))],  # parallel diagonal
    [((0, 0), (2, 0)), ((1, 0), (3, 0))],  # collinear, overlapping
    [((0, 0), (1, 0)), ((2, 0), (3, 0))],  # collinear, apart
])
def test_parallel_lines_do_not_cross(lines):
    assert _counts(lines).tolist() == [0, 0]


@pytest.mark.parametrize("lines", [
    [((0, 0), (1, 1)), ((1, 1), (2, 0))],  # one's object end is the other's label end
    [((0, 1), (1, 0)), ((2, 1), (1, 0))],  # same object point
    [((0, 0), (2, 0)), ((1, 0), (1, 1))],  # T: an endpoint touches the other line's middle
])
def test_touching_endpoints_do_not_cross(lines):
    assert _counts(lines).tolist() == [0, 0]


def test_segments_that_would_cross_if_extended_do_not():
    # The lines y = x and x + y = 3 meet at (1.5, 1.5), beyond both segments.
    assert _counts([((0, 0), (1, 1)), ((3, 0), (2, 1))]).tolist() == [0, 0]


def test_absent_object_does_not_count():
    lines = [((0, 1), (1, 0)), ((1, 1), (0, 0)), ((0.2, 2), (0.8, -1))]
    assert _counts(lines).tolist() == [2, 2, 2]
    assert _counts(lines, [True, False, True]).tolist() == [1, 0, 1]
    assert _counts(lines, [False, False, True]).tolist() == [0, 0, 0]


def test_batched_environments_are_independent():
    lab = np.array([[[0, 1], [1, 1]], [[0, 1], [1, 1]]], float)
    obj = np.array([[[1, 0], [0, 0]], [[0, 0], [1, 0]]], float)
    counts = crossing_counts(lab, obj, np.ones((2, 2), bool))
    assert counts.tolist() == [[1, 1], [0, 0]]


def test_vertical_leader_lines_do_not_cross():
    """Labels straight above their objects (no management): the projected leader lines never cross."""
    lay = Layout()
    rng = np.random.default_rng(0)
    b, n = 50, 20
    ground = rng.uniform([-14.0, -7.0], [14.0, 8.0], (b, n, 2))
    ground[0, :5] = [[0, -3], [0, 0], [0, 3], [0, 6], [2, 2]]  # some on the camera's own vertical plane
    lab3 = np.concatenate([ground, np.full((b, n, 1), lay.label_height)], -1)
    obj3 = np.concatenate([ground, np.full((b, n, 1), lay.collider_center_z)], -1)
    cam = Camera.default(b)
    lab_uv, _ = cam.project(lab3)
    obj_uv, _ = cam.project(obj3)
    assert crossing_counts(lab_uv, obj_uv, np.ones((b, n), bool)).sum() == 0
    # In screen space too, exactly vertical segments side by side.
    x = np.linspace(0.1, 0.9, 9)
    lab = np.stack([x, np.full_like(x, 0.8)], -1)[None]
    obj = np.stack([x, np.full_like(x, 0.3)], -1)[None]
    assert crossing_counts(lab, obj, np.ones((1, 9), bool)).sum() == 0


def test_int_is_twice_the_pairs():
    rng = np.random.default_rng(1)
    lab, obj = rng.uniform(0, 1, (4, 12, 2)), rng.uniform(0, 1, (4, 12, 2))
    present = rng.uniform(size=(4, 12)) < 0.8
    m = crossing_matrix(lab, obj, present)
    counts = crossing_counts(lab, obj, present)
    pairs = np.triu(m, 1).sum((1, 2))
    np.testing.assert_array_equal(counts.sum(-1), 2 * pairs)
    # Brute force with the textbook strict segment test.
    def cross(p1, p2, p3, p4):
        o = lambda a, b, c: np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
        return o(p1, p2, p3) * o(p1, p2, p4) < 0 and o(p3, p4, p1) * o(p3, p4, p2) < 0
    for e in range(4):
        for i in range(12):
            for j in range(12):
                want = i != j and present[e, i] and present[e, j] and cross(lab[e, i], obj[e, i], lab[e, j], obj[e, j])
                assert m[e, i, j] == want
