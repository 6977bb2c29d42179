"""The MjSpec scene builder and the batched label physics.

Pins the compiled model's object counts and names, the viewer camera's pose against the numpy camera, and the
label dynamics (impulse, drag 3 /s, 4 m/s speed cap per axis, square clamp, players on mocap).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rllabel.geometry.camera import Camera
from rllabel.scene import names
from rllabel.scene.build import PARKED_Z, build_scene
from rllabel.scene.layout import Layout
from rllabel.scene.sim import LabelPhysics, mocap_positions

FLOOR_GEOMS = {"court": 9, "campus": 1}  # court: floor, centre line and circle, 4 boundary lines, 2 keys
LAYOUT = Layout()
DT = LAYOUT.physics_dt
DECAY = 1.0 + DT * LAYOUT.drag / LAYOUT.label_mass  # MuJoCo's Euler integrates joint damping implicitly


# --- model structure ------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["court", "campus"])
@pytest.mark.parametrize("n", [1, 10, 23])
def test_object_counts(kind, n):
    model, index = build_scene(kind, n)
    assert model.nbody == 1 + 2 * n  # world + a player and its label per object
    assert model.njnt == 2 * n
    assert (model.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE).all()
    assert model.nu == 2 * n
    assert model.nmocap == n
    assert model.ntendon == n
    assert model.nsite == 2 * n
    assert model.ngeom == FLOOR_GEOMS[kind] + 3 * n
    assert model.ncam == 1
    assert index.num_objects == n
    for ids in (index.player_bodies, index.label_bodies, index.panels, index.colliders, index.boxes):
        assert (ids >= 0).all() and len(set(ids.tolist())) == n


@pytest.mark.parametrize("kind", ["court", "campus"])
@pytest.mark.parametrize("n", [1, 10, 23])
def test_every_component_is_named_uniquely(kind, n):
    model, _ = build_scene(kind, n)
    groups = {
        "body": (model.nbody, model.body),
        "joint": (model.njnt, model.joint),
        "geom": (model.ngeom, model.geom),
        "site": (model.nsite, model.site),
        "tendon": (model.ntendon, model.tendon),
        "actuator": (model.nu, model.actuator),
        "camera": (model.ncam, model.camera),
    }
    for what, (count, accessor) in groups.items():
        found = [accessor(i).name for i in range(count)]
        assert all(found), f"unnamed {what}: {found}"
        assert len(set(found)) == len(found), f"duplicate {what} names"


def test_names_module_spells_the_components():
    n = 3
    model, index = build_scene("court", n)
    obj = mujoco.mjtObj
    for i in range(n):
        for kind, name in [
            (obj.mjOBJ_BODY, names.player_body(i)), (obj.mjOBJ_BODY, names.label_body(i)),
            (obj.mjOBJ_GEOM, names.player_box(i)), (obj.mjOBJ_GEOM, names.player_collider(i)),
            (obj.mjOBJ_GEOM, names.label_panel(i)), (obj.mjOBJ_SITE, names.player_top(i)),
            (obj.mjOBJ_SITE, names.label_anchor(i)), (obj.mjOBJ_TENDON, names.leader_line(i)),
        ] + [(obj.mjOBJ_JOINT, names.label_joint(i, a)) for a in names.AXES] \
          + [(obj.mjOBJ_ACTUATOR, names.label_motor(i, a)) for a in names.AXES]:
            assert mujoco.mj_name2id(model, kind, name) >= 0, name
        assert model.geom_group[index.panels[i]] == names.GROUP_PANEL
        assert model.geom_group[index.colliders[i]] == names.GROUP_COLLIDER
        assert model.geom_group[index.boxes[i]] == names.GROUP_PLAYER
        # The label is a child of its player, so it follows the object.
        assert model.body_parentid[index.label_bodies[i]] == index.player_bodies[i]
    assert mujoco.mj_name2id(model, obj.mjOBJ_CAMERA, names.CAMERA) == index.camera >= 0
    assert mujoco.mj_name2id(model, obj.mjOBJ_GEOM, names.FLOOR) >= 0


def test_layout_sizes_reach_the_model():
    model, index = build_scene("court", 2)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(model.geom_size[index.panels[0]], [0.45, 0.004, 0.25])
    np.testing.assert_allclose(model.geom_size[index.boxes[0]], [0.25, 0.25, 0.5])
    np.testing.assert_allclose(model.geom_size[index.colliders[0]], [0.2, 0.2, 0.3])
    np.testing.assert_allclose(model.body_mass[index.label_bodies], LAYOUT.label_mass)
    np.testing.assert_allclose(model.dof_damping, LAYOUT.drag * LAYOUT.label_mass)
    assert model.opt.timestep == pytest.approx(DT)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    # The panel faces the viewer: its normal (local y, the thin axis) is the camera's viewing direction.
    panel_rot = data.geom_xmat[index.panels[0]].reshape(3, 3)
    cam = Camera.default()
    np.testing.assert_allclose(panel_rot[:, 0], cam.rot[0][:, 0], atol=1e-9)  # width along camera right
    np.testing.assert_allclose(panel_rot[:, 2], cam.rot[0][:, 1], atol=1e-9)  # height along camera up
    np.testing.assert_allclose(np.abs(panel_rot[:, 1]), np.abs(cam.rot[0][:, 2]), atol=1e-9)


# --- camera ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["court", "campus"])
def test_viewer_camera_matches_numpy_camera(kind):
    model, index = build_scene(kind, 2)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = Camera.default()
    pos = data.cam_xpos[index.camera]
    rot = data.cam_xmat[index.camera].reshape(3, 3)  # columns: camera x (right), y (up), z (back)
    np.testing.assert_allclose(pos, [0.0, -12.0, 11.0], atol=1e-9)
    np.testing.assert_allclose(pos, cam.pos[0], atol=1e-9)
    np.testing.assert_allclose(rot, cam.rot[0], atol=1e-7)
    forward = -rot[:, 2]
    s = np.sqrt(0.5)
    np.testing.assert_allclose(forward, [0.0, s, -s], atol=1e-7)  # along +y, 45 degrees down
    assert model.cam_fovy[index.camera] == pytest.approx(60.0)
    assert cam.fovy == pytest.approx(60.0)


# --- label dynamics -------------------------------------------------------------------------------------
def _physics(n=2, envs=2, layout=LAYOUT):
    phys = LabelPhysics("court", n, envs, layout=layout, nthread=1)
    pos = np.array([[2.0 * i, 0.0] for i in range(n)])
    phys.set_mocap(np.arange(envs), np.broadcast_to(pos, (envs, n, 2)), np.ones((envs, n), bool))
    return phys, pos


def _decision(phys, delta_v, steps=5, mocap=None):
    """One decision: ``delta_v`` [B, N, 2] as an impulse on the first physics step, then nothing."""
    b, n = phys.num_envs, phys.num_objects
    force = np.zeros((b, steps, n, 2))
    force[:, 0] = phys.impulse_force(np.asarray(delta_v, float))
    if mocap is None:
        mocap = np.broadcast_to(phys.mocap[:, None], (b, steps, n, 3)).copy()
    return phys.step(force, mocap)


def test_impulse_then_drag():
    phys, _ = _physics()
    dv = np.zeros((2, 2, 2))
    dv[0, 0, 0] = 3.0  # env 0, label 0, +x
    dv[1, 1, 1] = -3.0  # env 1, label 1, -y
    qs, vs = [], []
    q, v = _decision(phys, dv)
    qs.append(q); vs.append(v)
    for _ in range(3):
        q, v = _decision(phys, np.zeros((2, 2, 2)))
        qs.append(q); vs.append(v)
    q, v = np.concatenate(qs, 1), np.concatenate(vs, 1)  # [B, 20, N, 2]
    k = np.arange(1, q.shape[1] + 1)
    expected = 3.0 / DECAY**k
    np.testing.assert_allclose(v[0, :, 0, 0], expected, rtol=1e-9)
    np.testing.assert_allclose(v[1, :, 1, 1], -expected, rtol=1e-9)
    # Semi-implicit Euler: the position advances with the new velocity.
    np.testing.assert_allclose(q[0, :, 0, 0], DT * np.cumsum(expected), rtol=1e-9)
    # Nothing else moved.
    untouched = np.ones((2, 2, 2), bool)
    untouched[0, 0, 0] = untouched[1, 1, 1] = False
    assert np.abs(v.transpose(0, 2, 3, 1)[untouched]).max() == 0.0
    assert np.abs(q.transpose(0, 2, 3, 1)[untouched]).max() == 0.0
    # After 20 steps (0.4 s) of drag 3 /s: 1.06^-20, close to e^-1.2.
    np.testing.assert_allclose(phys.velocities[0, 0, 0], 3.0 / DECAY**20, rtol=1e-9)


@pytest.mark.parametrize("square_half", [50.0, LAYOUT.square_half])
def test_speed_cap_holds_after_repeated_full_impulses(square_half):
    # A wide square first, so the cap is seen on its own; then the default one, where the labels also
    # reach the edge (velocity zeroed there) and the cap must hold all the same.
    wide = square_half > LAYOUT.square_half
    phys, _ = _physics(layout=Layout(square_half=square_half))
    cap = LAYOUT.speed_cap
    speeds = []
    for sign in (1.0, -1.0):
        for j in range(6):
            dv = np.full((2, 2, 2), sign * cap)
            dv[1] *= 2.0  # env 1 asks for more than the cap in one go
            _, v = _decision(phys, dv)
            speeds.append(np.abs(v).max())
            assert np.abs(v).max() <= cap + 1e-9
            if wide and (sign > 0 or j > 0):  # (the first reversal only brakes env 0)
                # The impulse brings the velocity right up to the cap (less one step of drag).
                np.testing.assert_allclose(v[:, 0], sign * cap / DECAY, rtol=1e-9)
    assert max(speeds) == pytest.approx(cap / DECAY)


def test_square_clamp():
    phys, _ = _physics()
    half = LAYOUT.square_half
    dv = np.zeros((2, 2, 2))
    dv[:, :, 0] = 4.0  # into the +x edge
    dv[:, :, 1] = 0.5  # and slowly along it
    at_edge_seen = False
    for _ in range(8):
        q, v = _decision(phys, dv)
        assert np.abs(q).max() <= half + 1e-12
        assert np.abs(phys.offsets).max() <= half + 1e-12
        edge = q[..., 0] >= half
        at_edge_seen |= bool(edge.any())
        # The velocity component into the edge is zeroed; the one along it is kept.
        assert (v[..., 0][edge] == 0.0).all()
        assert (np.abs(v[..., 1][edge]) > 0).all()
    assert at_edge_seen
    np.testing.assert_allclose(phys.offsets[..., 0], half)
    assert (phys.velocities[..., 0] == 0.0).all()
    y_before = phys.offsets[..., 1].copy()
    # Pushing back out leaves the edge at once.
    q, v = _decision(phys, np.stack([np.full((2, 2), -2.0), np.zeros((2, 2))], -1))
    assert (q[:, 0, :, 0] < half).all() and (v[..., 0] < 0).all()
    assert (q[:, :, :, 1] > y_before[:, None]).all()  # the along-edge motion carried on
    # The -x and -y edges too.
    for _ in range(10):
        q, v = _decision(phys, np.full((2, 2, 2), -4.0))
        assert q.min() >= -half - 1e-12
        assert (v[q <= -half] == 0.0).all()
    np.testing.assert_allclose(phys.offsets, -half)


def test_players_move_where_told_and_labels_follow():
    phys, pos = _physics(n=3, envs=2)
    steps = 10
    t = np.arange(1, steps + 1)[:, None]
    # Env 0: player 0 walks along +x, player 1 along -y, player 2 absent (parked). Env 1: all still.
    track0 = np.stack([pos[0] + t * np.array([0.05, 0.0]), pos[1] + t * np.array([0.0, -0.08]),
                       np.broadcast_to(pos[2], (steps, 2))], 1)
    present0 = np.array([True, True, False])
    mocap = np.empty((2, steps, 3, 3))
    mocap[0] = mocap_positions(track0, np.broadcast_to(present0, (steps, 3)))
    mocap[1] = mocap_positions(np.broadcast_to(pos, (steps, 3, 2)), np.ones((steps, 3), bool))
    force = np.zeros((2, steps, 3, 2))
    offsets = np.array([[0.3, -0.2], [0.0, 0.5], [-0.4, 0.1]])
    phys.set_labels(np.arange(2), offsets=np.broadcast_to(offsets, (2, 3, 2)))
    q, v = phys.step(force, mocap)
    # Labels slide relative to their objects: a moving object does not move its label's offset.
    np.testing.assert_allclose(q, np.broadcast_to(offsets, q.shape), atol=1e-12)
    assert np.abs(v).max() == 0.0
    for env in range(2):
        data = phys.data_for(env)
        idx = phys.index
        np.testing.assert_allclose(data.xpos[idx.player_bodies], mocap[env, -1], atol=1e-12)
        np.testing.assert_allclose(data.mocap_pos[idx.mocap], mocap[env, -1], atol=1e-12)
        label_world = mocap[env, -1] + np.concatenate([offsets, np.full((3, 1), LAYOUT.label_height)], -1)
        np.testing.assert_allclose(data.geom_xpos[idx.panels], label_world, atol=1e-12)
        np.testing.assert_allclose(data.xpos[idx.label_bodies], label_world, atol=1e-12)
    np.testing.assert_allclose(mocap[0, -1, 0], [pos[0][0] + 0.5, pos[0][1], 0.0])
    np.testing.assert_allclose(mocap[0, -1, 1], [pos[1][0], pos[1][1] - 0.8, 0.0])
    assert mocap[0, -1, 2, 2] == PARKED_Z


def test_rollout_matches_plain_mj_step():
    """The batched rollout is ordinary MuJoCo stepping: same result as mj_step with ctrl and mocap set."""
    phys, _ = _physics(n=2, envs=1)
    dv = np.array([[[1.5, -2.0], [-0.7, 3.3]]])
    force = np.zeros((1, 5, 2, 2))
    force[:, 0] = phys.impulse_force(dv)
    mocap = np.broadcast_to(phys.mocap[:, None], (1, 5, 2, 3)).copy()
    mocap[0, :, 0, 0] += np.linspace(0.1, 0.5, 5)
    q, v = phys.step(force, mocap)
    model = phys.model
    data = mujoco.MjData(model)
    for s in range(5):
        data.ctrl[:] = force[0, s].ravel()
        data.mocap_pos[:] = mocap[0, s]
        mujoco.mj_step(model, data)
        np.testing.assert_allclose(data.qpos, q[0, s].ravel(), atol=1e-12)
        np.testing.assert_allclose(data.qvel, v[0, s].ravel(), atol=1e-12)
