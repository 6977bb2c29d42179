"""Build the MJCF scene for N objects with MuJoCo's MjSpec.

Why MjSpec rather than a fixed XML: a batch must hold scenes with different object counts, so the model
is generated for the largest count the data needs; padded objects are parked under the floor and masked
out of every metric. The static part (floor, camera, visual settings) stays in ``assets/mjcf`` where a
reader can see it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from rllabel.errors import RLLabelError
from rllabel.geometry.camera import head_rotation
from rllabel.resources import assets_dir
from rllabel.scene import names
from rllabel.scene.layout import Layout

ASSETS = assets_dir()
SCENE_FILES = {"court": ASSETS / "court.xml", "campus": ASSETS / "campus.xml"}
PARKED_Z = -50.0
"""Height at which absent (padded or not yet entered) objects wait, out of view and out of every ray."""

TEAM_MATERIALS = {"home": "team_home", "away": "team_away", None: "team_none"}


@dataclass(frozen=True)
class SceneIndex:
    """Name-to-id lookups cached once after compiling, so hot paths index arrays directly."""

    num_objects: int
    camera: int
    mocap: np.ndarray
    """[N] mocap index of each player."""
    player_bodies: np.ndarray
    label_bodies: np.ndarray
    qpos_adr: np.ndarray
    """[N, 2] qpos address of label i's x and y slide joints."""
    qvel_adr: np.ndarray
    actuators: np.ndarray
    """[N, 2] actuator ids (x, y)."""
    panels: np.ndarray
    colliders: np.ndarray
    boxes: np.ndarray


def panel_quat(cam_rot: np.ndarray) -> np.ndarray:
    """Quaternion of a panel geom parallel to the image plane (a screen-aligned billboard).

    The panel's local x is the camera's right, local z the camera's up and local y (the thin axis) the
    camera's forward, so a box of half sizes (w/2, t, h/2) faces the viewer.
    """
    right, up, back = cam_rot[:, 0], cam_rot[:, 1], cam_rot[:, 2]
    mat = np.stack([right, -back, up], axis=1)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat.reshape(-1))
    return quat


def build_spec(kind: str, num_objects: int, layout: Layout = Layout(), teams: tuple | None = None) -> mujoco.MjSpec:
    """The editable MjSpec of a ``kind`` ('court' or 'campus') scene with ``num_objects`` players and labels."""
    if kind not in SCENE_FILES:
        raise RLLabelError(f"unknown scene kind {kind!r}; expected one of {sorted(SCENE_FILES)}")
    if num_objects < 1:
        raise RLLabelError(f"a scene needs at least one object, got {num_objects}")
    spec = mujoco.MjSpec.from_file(str(SCENE_FILES[kind]))
    world = spec.worldbody
    ox, oy, oz = layout.object_box
    cx, cy, cz = layout.collider_box
    quat = panel_quat(head_rotation(0.0, 45.0))
    for i in range(num_objects):
        team = teams[i] if teams is not None and i < len(teams) else None
        player = world.add_body(name=names.player_body(i), mocap=True, pos=[0.0, 0.0, PARKED_Z])
        player.add_geom(
            name=names.player_box(i), type=mujoco.mjtGeom.mjGEOM_BOX, size=[ox / 2, oy / 2, oz / 2],
            pos=[0, 0, oz / 2], material=TEAM_MATERIALS.get(team, "team_none"), group=names.GROUP_PLAYER,
            contype=0, conaffinity=0,
        )
        player.add_geom(
            name=names.player_collider(i), type=mujoco.mjtGeom.mjGEOM_BOX, size=[cx / 2, cy / 2, cz / 2],
            pos=[0, 0, layout.collider_center_z], material="ray_collider", group=names.GROUP_COLLIDER,
            contype=0, conaffinity=0,
        )
        player.add_site(name=names.player_top(i), pos=[0, 0, oz], size=[0.02, 0, 0])
        label = player.add_body(name=names.label_body(i), pos=[0, 0, layout.label_height])
        label.mass = layout.label_mass
        label.inertia = [1e-3, 1e-3, 1e-3]
        label.explicitinertial = True
        for axis, vec in zip(names.AXES, ([1, 0, 0], [0, 1, 0])):
            label.add_joint(
                name=names.label_joint(i, axis), type=mujoco.mjtJoint.mjJNT_SLIDE, axis=vec,
                # The range documents the label's square; it is enforced exactly by LabelPhysics.step's
                # clamp (position clipped, outward velocity zeroed, as in the authors' code) rather than
                # by MuJoCo's soft limit constraint, which lets a fast label overshoot and bounce back.
                range=[-layout.square_half, layout.square_half], limited=mujoco.mjtLimited.mjLIMITED_FALSE,
                damping=layout.drag * layout.label_mass,
            )
        label.add_geom(
            name=names.label_panel(i), type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[layout.panel_width / 2, 0.004, layout.panel_height / 2], quat=quat,
            material="label_panel", group=names.GROUP_PANEL, contype=0, conaffinity=0, mass=0,
        )
        label.add_site(name=names.label_anchor(i), pos=[0, 0, -layout.panel_height / 2], size=[0.02, 0, 0])
    for i in range(num_objects):
        tendon = spec.add_tendon(name=names.leader_line(i), width=0.015, material="leader")
        tendon.wrap_site(names.player_top(i))
        tendon.wrap_site(names.label_anchor(i))
        for axis in names.AXES:
            spec.add_actuator(
                name=names.label_motor(i, axis), target=names.label_joint(i, axis),
                trntype=mujoco.mjtTrn.mjTRN_JOINT, gear=[1, 0, 0, 0, 0, 0],
            )
    return spec


def index_model(model: mujoco.MjModel, num_objects: int) -> SceneIndex:
    """Look every component up once by name."""
    obj = mujoco.mjtObj
    ids = lambda kind, fn: np.array([mujoco.mj_name2id(model, kind, fn(i)) for i in range(num_objects)])
    joints = np.stack([ids(obj.mjOBJ_JOINT, lambda i, a=a: names.label_joint(i, a)) for a in names.AXES], axis=1)
    acts = np.stack([ids(obj.mjOBJ_ACTUATOR, lambda i, a=a: names.label_motor(i, a)) for a in names.AXES], axis=1)
    players = ids(obj.mjOBJ_BODY, names.player_body)
    return SceneIndex(
        num_objects=num_objects,
        camera=mujoco.mj_name2id(model, obj.mjOBJ_CAMERA, names.CAMERA),
        mocap=model.body_mocapid[players].copy(),
        player_bodies=players,
        label_bodies=ids(obj.mjOBJ_BODY, names.label_body),
        qpos_adr=model.jnt_qposadr[joints].copy(),
        qvel_adr=model.jnt_dofadr[joints].copy(),
        actuators=acts,
        panels=ids(obj.mjOBJ_GEOM, names.label_panel),
        colliders=ids(obj.mjOBJ_GEOM, names.player_collider),
        boxes=ids(obj.mjOBJ_GEOM, names.player_box),
    )


@lru_cache(maxsize=32)
def build_scene(kind: str, num_objects: int, layout: Layout = Layout(), teams: tuple | None = None):
    """Compiled ``(MjModel, SceneIndex)`` for ``num_objects`` objects; cached because compiling costs ~10 ms/object."""
    model = build_spec(kind, num_objects, layout, teams).compile()
    return model, index_model(model, num_objects)


def face_panels(data: mujoco.MjData, index: SceneIndex, cam_pos: np.ndarray, facing: str = "camera",
                cam_rot: np.ndarray | None = None) -> None:
    """Turn every panel geom towards the camera in ``data`` (after ``mj_kinematics``/``mj_forward``).

    Panels in the compiled model face the default camera as a screen-aligned billboard. The metric
    geometry turns each panel towards the camera position (``Layout.panel_facing``); this writes the same
    orientation into ``data.geom_xmat`` so that MuJoCo's ray casting and renderer see exactly the panels
    the numpy geometry measures. The physics never reads these (panels are massless, contact-free).
    """
    from rllabel.geometry.camera import Camera, head_rotation
    from rllabel.geometry.occlusion import panel_frames

    rot = head_rotation(0.0, 45.0) if cam_rot is None else cam_rot
    cam = Camera(np.asarray(cam_pos, float)[None], np.asarray(rot, float)[None])
    right, up, normal = panel_frames(cam, data.geom_xpos[index.panels][None], facing)
    mats = np.stack([right[0], -normal[0], up[0]], axis=-1)  # columns: geom x (width), y (thin), z (height)
    data.geom_xmat[index.panels] = mats.reshape(-1, 9)
