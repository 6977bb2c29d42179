"""The numpy projection against MuJoCo's own render of the 'viewer' camera at 1920 x 1080.

Tolerance: within 2 px. A label panel is a flat rectangle parallel to the image plane, so the centroid
of its segmentation pixels is its projected centre and the projected corners bound its pixels; a player's
box is a convex solid, so the projections of its 8 corners bound its silhouette.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from rllabel.geometry.camera import SCREEN_H, SCREEN_W, Camera  # noqa: E402
from rllabel.geometry.occlusion import SceneState, panel_frames, project_state  # noqa: E402
from rllabel.scene import names  # noqa: E402
from rllabel.scene.build import build_scene, face_panels  # noqa: E402
from rllabel.scene.layout import Layout  # noqa: E402

TOL_PX = 2.0
LAY = Layout()
PLAYERS = np.array([[-8.0, -2.0], [-4.0, 3.0], [0.0, -1.0], [4.0, 6.0], [8.0, 1.0], [5.0, -3.0], [-2.0, 9.0]])
OFFSETS = np.array([[0.0, 0.0], [1.2, -1.2], [-0.8, 0.5], [0.3, 1.2], [-1.2, -1.2], [0.6, 0.2], [-1.0, 1.1]])
N = len(PLAYERS)


@pytest.fixture(scope="module")
def rendered():
    model, index = build_scene("court", N, LAY)
    data = mujoco.MjData(model)
    data.mocap_pos[index.mocap] = np.concatenate([PLAYERS, np.zeros((N, 1))], -1)
    for i in range(N):
        data.qpos[index.qpos_adr[i]] = OFFSETS[i]
    mujoco.mj_forward(model, data)
    face_panels(data, index, Camera.default().pos[0], LAY.panel_facing)
    # Leader lines are hidden so that they cannot cover a few of a panel's pixels.
    option = mujoco.MjvOption()
    option.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = 0
    try:
        renderer = mujoco.Renderer(model, height=SCREEN_H, width=SCREEN_W)
    except Exception as exc:  # no OpenGL here
        pytest.skip(f"MuJoCo offscreen rendering unavailable: {exc}")
    try:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera=names.CAMERA, scene_option=option)
        seg = renderer.render().copy()
        renderer.disable_segmentation_rendering()
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera=names.CAMERA, scene_option=option)
        depth = renderer.render().copy()
    finally:
        renderer.close()
    return model, index, data, seg, depth


def _mask(seg, geom_id):
    return (seg[..., 0] == geom_id) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))


def _pixel_box(mask):
    """Pixel extent (col_min, row_min), (col_max, row_max) in continuous pixel coordinates (edges)."""
    rows, cols = np.nonzero(mask)
    return np.array([cols.min(), rows.min()], float), np.array([cols.max() + 1, rows.max() + 1], float)


def _project_px(points):
    cam = Camera.default()
    uv, depth = cam.project(np.asarray(points, float)[None])
    return cam.uv_to_pixels(uv)[0], depth[0]


def _panel_corners(centre):
    cam = Camera.default()
    right, up, _ = panel_frames(cam, np.asarray(centre, float)[None, None], LAY.panel_facing)
    right, up = right[0, 0], up[0, 0]
    return np.array([centre + sx * LAY.panel_width / 2 * right + sy * LAY.panel_height / 2 * up
                     for sx in (-1, 1) for sy in (-1, 1)])


def _label_world():
    return np.concatenate([PLAYERS + OFFSETS, np.full((N, 1), LAY.label_height)], -1)


def test_scene_places_panels_where_the_geometry_expects(rendered):
    _, index, data, _, _ = rendered
    np.testing.assert_allclose(data.geom_xpos[index.panels], _label_world(), atol=1e-12)


def test_panel_centroids_match_projection(rendered):
    _, index, _, seg, _ = rendered
    centres = _label_world()
    proj_px, _ = _project_px(centres)
    errors = []
    for i in range(N):
        mask = _mask(seg, index.panels[i])
        lo, hi = _project_px(_panel_corners(centres[i]))[0].min(0), _project_px(_panel_corners(centres[i]))[0].max(0)
        assert (lo >= 0).all() and (hi <= [SCREEN_W, SCREEN_H]).all(), "test layout: panel must be on screen"
        # Unoccluded: about the projected quadrilateral's area (so the centroid is the whole panel's).
        quad = _project_px(_panel_corners(centres[i]))[0][[0, 1, 3, 2]]
        area = 0.5 * abs(np.dot(quad[:, 0], np.roll(quad[:, 1], 1)) - np.dot(quad[:, 1], np.roll(quad[:, 0], 1)))
        assert abs(mask.sum() - area) <= 0.06 * area, (i, mask.sum(), area)
        rows, cols = np.nonzero(mask)
        centroid = np.array([cols.mean(), rows.mean()]) + 0.5  # pixel centres
        errors.append(np.abs(centroid - proj_px[i]).max())
    assert max(errors) <= TOL_PX, errors


def test_panel_corners_bound_its_pixels(rendered):
    _, index, _, seg, _ = rendered
    centres = _label_world()
    for i in range(N):
        corners_px, _ = _project_px(_panel_corners(centres[i]))
        lo, hi = corners_px.min(0), corners_px.max(0)
        plo, phi = _pixel_box(_mask(seg, index.panels[i]))
        np.testing.assert_allclose(plo, lo, atol=TOL_PX, err_msg=f"panel {i} min")
        np.testing.assert_allclose(phi, hi, atol=TOL_PX, err_msg=f"panel {i} max")


def test_panel_depth_matches_projection(rendered):
    """MuJoCo's depth at the panel's projected centre is the numpy depth (less up to its 4 mm half thickness)."""
    _, _, _, _, depth = rendered
    centres = _label_world()
    px, d = _project_px(centres)
    for i in range(N):
        col, row = np.floor(px[i]).astype(int)
        # The panel turns towards the camera, so its depth varies across it: within the half pixel between
        # the pixel centre and the projected centre that is under a centimetre at these distances.
        assert depth[row, col] == pytest.approx(d[i] - 0.004, abs=0.012)


def test_project_state_agrees_with_camera(rendered):
    """The tangent-space quantities the occlusion test uses are the same projection."""
    cam = Camera.default()
    state = SceneState(_label_world()[None], PLAYERS[None], np.ones((1, N), bool))
    proj = project_state(cam, state, LAY)
    uv = cam.tangent_to_uv(proj.label_tan)
    np.testing.assert_allclose(cam.uv_to_pixels(uv)[0], _project_px(_label_world())[0], atol=1e-9)


def test_player_boxes_bounded_by_projected_corners(rendered):
    _, index, data, seg, _ = rendered
    half = np.array(LAY.object_box) / 2
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
    others = np.concatenate([index.panels, index.boxes])
    checked = 0
    for i in range(N):
        centre = np.array([*PLAYERS[i], LAY.object_box[2] / 2])
        np.testing.assert_allclose(data.geom_xpos[index.boxes[i]], centre, atol=1e-12)
        corners_px, _ = _project_px(centre + signs * half)
        lo, hi = corners_px.min(0), corners_px.max(0)
        # Unoccluded: no other panel or box has pixels inside this box's projected bounds (pad 3 px).
        c0, r0 = np.maximum(np.floor(lo).astype(int) - 3, 0)
        c1, r1 = np.minimum(np.ceil(hi).astype(int) + 3, [SCREEN_W, SCREEN_H])
        window = seg[r0:r1, c0:c1]
        is_geom = window[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        if any(((window[..., 0] == g) & is_geom).any() for g in others if g != index.boxes[i]):
            continue
        plo, phi = _pixel_box(_mask(seg, index.boxes[i]))
        np.testing.assert_allclose(plo, lo, atol=TOL_PX, err_msg=f"box {i} min")
        np.testing.assert_allclose(phi, hi, atol=TOL_PX, err_msg=f"box {i} max")
        checked += 1
    assert checked >= N - 2, checked
