"""LabelPlacer's clocks, dynamics, appearing and vanishing objects and outputs, with stub policies."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.envs.config import env_config
from rllabel.runtime import LabelPlacer, camera_from_unity, camera_from_webxr, fovy_from_projection
from rllabel.runtime.conventions import mujoco_to_webxr, unity_to_mujoco, webxr_to_mujoco
from rllabel.runtime.dynamics import substep

CFG = env_config("nba")
LAY = CFG.layout


class Const:
    """A policy that always returns the same action and counts its calls."""

    def __init__(self, action=(1.0, 0.0)):
        self.action = np.asarray(action, float)
        self.calls = []

    def __call__(self, own, neigh, mask):
        self.calls.append((own.copy(), neigh.copy(), mask.copy()))
        return np.tile(self.action, (own.shape[0], 1))


def objects(n=3):
    pos = np.stack([np.linspace(-2, 2, n), np.zeros(n)], -1)
    return list(range(n)), pos, np.zeros((n, 2))


def test_impulse_drag_and_cap_match_mujoco_euler():
    """One decision of a full action: v = 3 m/s / (1 + 0.02 * 3) after the impulse, then drag only."""
    pol = Const((1.0, -0.5))
    placer = LabelPlacer(pol, config=CFG)
    ids, pos, vel = objects(1)
    out = [placer.update(ids, pos, vel, dt=0.02).offsets[0] for _ in range(6)]
    v = np.array([3.0, -1.5]) / 1.06
    q = np.zeros(2)
    expect = [q.copy()]
    for s in range(5):
        q = q + 0.02 * v
        expect.append(q.copy())
        v = v / 1.06
    np.testing.assert_allclose(np.array(out), np.array(expect), atol=1e-12)
    assert len(pol.calls) == 2  # decisions at t = 0 and t = 0.1


def test_speed_cap_and_square_clamp():
    placer = LabelPlacer(Const((1.0, 1.0)), config=CFG)
    ids, pos, vel = objects(1)
    for _ in range(100):
        out = placer.update(ids, pos, vel, dt=0.02)
        assert np.all(np.abs(placer._v1) <= LAY.speed_cap + 1e-12)
    np.testing.assert_allclose(out.offsets[0], [LAY.square_half, LAY.square_half])
    assert np.all(placer._v1 == 0.0)  # outward velocity zeroed at the edge


def test_substep_clamps_every_step():
    q, v = substep(np.array([[1.19, 0.0]]), np.array([[2.0, -1.0]]), None, LAY)
    assert q[0, 0] == LAY.square_half and v[0, 0] == 0.0 and v[0, 1] < 0


@pytest.mark.parametrize("hz", [60, 72, 90, 144])
def test_decisions_every_tenth_of_a_second_of_app_time(hz):
    pol = Const()
    placer = LabelPlacer(pol, config=CFG)
    ids, pos, vel = objects()
    frames = int(round(2.0 * hz))
    for _ in range(frames + 1):
        placer.update(ids, pos, vel, dt=1.0 / hz)
    assert len(pol.calls) == 21  # t = 0, 0.1, ..., 2.0
    assert placer.time == pytest.approx(2.0)


def test_interpolation_between_physics_steps_is_continuous():
    placer = LabelPlacer(Const((0.6, 0.2)), config=CFG)
    ids, pos, vel = objects(2)
    prev = None
    for _ in range(300):
        off = placer.update(ids, pos, vel, dt=1 / 90).offsets
        if prev is not None:
            assert np.abs(off - prev).max() <= LAY.speed_cap / 90 + 1e-9  # never a jump
        prev = off


def test_long_frame_is_clamped():
    pol = Const()
    placer = LabelPlacer(pol, config=CFG, max_frame_dt=0.25)
    ids, pos, vel = objects()
    placer.update(ids, pos, vel)
    out = placer.update(ids, pos, vel, dt=5.0)
    assert out.time == pytest.approx(0.25) and len(pol.calls) == 3


def test_new_object_starts_above_its_object_with_a_fresh_frame_stack():
    pol = Const((1.0, 0.0))
    placer = LabelPlacer(pol, config=CFG)
    for f in range(12):  # two objects for 0.22 s: their labels move
        placer.update([0, 1], [[0, 0], [3, 0]], np.zeros((2, 2)), dt=0.02)
    out = placer.update([0, 1, "new"], [[0, 0], [3, 0], [-3, 0]], np.zeros((3, 2)), dt=0.02)
    assert out.ids == [0, 1, "new"]
    assert np.abs(out.offsets[:2]).max() > 0.1
    np.testing.assert_array_equal(out.offsets[2], [0.0, 0.0])
    for _ in range(4):  # to the next decision (t = 0.3)
        placer.update([0, 1, "new"], [[0, 0], [3, 0], [-3, 0]], np.zeros((3, 2)), dt=0.02)
    own = pol.calls[-1][0].reshape(3, CFG.observation.frame_stack, -1)
    assert np.all(own[2] == own[2, :1])  # the new label's stack holds its first observation in every frame
    assert not np.all(own[0] == own[0, :1])  # an old label's stack holds different frames


def test_vanished_object_is_dropped_at_the_next_decision():
    placer = LabelPlacer(Const((1.0, 0.0)), config=CFG)
    ids, pos, vel = objects(2)
    for _ in range(8):
        placer.update(ids, pos, vel, dt=0.02)  # t = 0.14
    out = placer.update([0], pos[:1], vel[:1], dt=0.02)  # t = 0.16: object 1 missing
    assert out.ids == [0] and placer.num_labels == 2  # hidden, not yet forgotten
    for _ in range(3):
        placer.update([0], pos[:1], vel[:1], dt=0.02)  # t = 0.2: a decision drops it
    assert placer.num_labels == 1
    out = placer.update(ids, pos, vel, dt=0.02)  # back: a new label, at rest above its object
    np.testing.assert_array_equal(out.offsets[1], [0.0, 0.0])


def test_short_dropout_between_decisions_keeps_the_label():
    placer = LabelPlacer(Const((1.0, 0.0)), config=CFG)
    ids, pos, vel = objects(2)
    for _ in range(7):
        placer.update(ids, pos, vel, dt=0.02)  # t = 0.12
    before = placer.update(ids, pos, vel, dt=0.02).offsets[1].copy()  # t = 0.14
    placer.update([0], pos[:1], vel[:1], dt=0.02)  # t = 0.16: missing for one frame
    out = placer.update(ids, pos, vel, dt=0.02)  # t = 0.18: back before the decision at 0.2
    assert out.offsets[1][0] > before[0]  # kept moving: the same label


def test_zero_objects():
    pol = Const()
    placer = LabelPlacer(pol, config=CFG)
    out = placer.update([], np.zeros((0, 2)), np.zeros((0, 2)), dt=0.02)
    assert len(out) == 0 and out.label_pos.shape == (0, 3) and out.offsets.shape == (0, 2)
    ids, pos, vel = objects()
    placer.update(ids, pos, vel, dt=0.02)
    for _ in range(6):
        out = placer.update([], [], None, dt=0.02)
    assert len(out) == 0 and placer.num_labels == 0


def test_outputs_geometry():
    placer = LabelPlacer(Const((0.0, 0.0)), config=CFG)
    pos3 = np.array([[1.0, 2.0, 0.5], [0.0, 0.0, 0.0]])
    out = placer.update(["a", "b"], pos3, np.zeros((2, 3)), dt=0.0)
    np.testing.assert_allclose(out.label_pos, pos3 + [0, 0, LAY.label_height])
    np.testing.assert_allclose(out.leader_object_end, pos3 + [0, 0, LAY.object_box[2]])
    np.testing.assert_allclose(out.leader_label_end, out.label_pos - [0, 0, LAY.panel_height / 2])
    assert out.label_uv.shape == (2, 2) and np.all((out.label_uv > 0) & (out.label_uv < 1))


def test_velocity_estimate_when_not_given():
    pol = Const((0.0, 0.0))
    placer = LabelPlacer(pol, config=CFG)
    for f in range(6):
        placer.update(["a", "b"], [[0.0 + 0.03 * f, 0.0], [2.0, 0.0]], dt=0.02)
    given = LabelPlacer(Const((0.0, 0.0)), config=CFG)
    for f in range(6):
        given.update(["a", "b"], [[0.0 + 0.03 * f, 0.0], [2.0, 0.0]], [[1.5, 0.0], [0.0, 0.0]], dt=0.02)
    # The newest frame of the stack (t = 0.1) sees the estimated 1.5 m/s; older frames differ, since a
    # new id has no estimate yet.
    newest = slice(0, 18)
    np.testing.assert_allclose(pol.calls[-1][0][:, newest], given.policy.calls[-1][0][:, newest], atol=1e-9)
    np.testing.assert_allclose(pol.calls[-1][1], given.policy.calls[-1][1], atol=1e-9)


def test_unity_and_webxr_cameras_are_the_authors_camera():
    from rllabel.geometry.camera import Camera

    ref = Camera.default(1)
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    pos, rot = camera_from_unity((0, 11, -12), right=(1, 0, 0), up=(0, c, s), forward=(0, -s, c))
    np.testing.assert_allclose(pos, ref.pos[0], atol=1e-12)
    np.testing.assert_allclose(rot, ref.rot[0], atol=1e-12)
    m = np.eye(4)
    m[:3, :3] = mujoco_to_webxr(ref.rot[0].T).T  # the WebXR view matrix of the same camera
    m[:3, 3] = mujoco_to_webxr(ref.pos[0])
    pos2, rot2 = camera_from_webxr(m.T.ravel())  # as WebXR stores it (column-major)
    np.testing.assert_allclose(pos2, ref.pos[0], atol=1e-12)
    np.testing.assert_allclose(rot2, ref.rot[0], atol=1e-12)
    np.testing.assert_allclose(unity_to_mujoco([1, 2, 3]), [1, 3, 2])
    assert unity_to_mujoco([]).shape == (0, 3)  # a frame without objects
    np.testing.assert_allclose(webxr_to_mujoco(mujoco_to_webxr([[1.0, 2.0, 3.0]])), [[1.0, 2.0, 3.0]])
    f = 1 / np.tan(np.radians(30))
    proj = np.array([[f / (16 / 9), 0, 0, 0], [0, f, 0, 0], [0, 0, -1, -0.2], [0, 0, -1, 0]])
    fovy, aspect = fovy_from_projection(proj)
    assert fovy == pytest.approx(60.0) and aspect == pytest.approx(16 / 9)


def test_scaled_camera_rotation_is_orthonormalised():
    from rllabel.geometry.camera import Camera

    ref = Camera.default(1)
    m = np.eye(4)
    m[:3, :3] = ref.rot[0] * 2.0
    m[:3, 3] = ref.pos[0]
    a = LabelPlacer(Const((0.0, 0.0)), config=CFG).update([1], [[0.5, 0.5]], [[0.0, 0.0]], camera=m)
    b = LabelPlacer(Const((0.0, 0.0)), config=CFG).update([1], [[0.5, 0.5]], [[0.0, 0.0]])
    np.testing.assert_allclose(a.label_uv, b.label_uv, atol=1e-12)
