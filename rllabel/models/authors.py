"""The RL-Label authors' trained policies (ML-Agents ONNX exports) as an rllabel placement method.

The authors published 11 trained policies (``authors_models/`` in the data folder; never shipped with
rllabel). Running them inside rllabel's environment is the yardstick for rllabel's own training: the same
task, the same reward, observed the way the authors' agent observed it. This module rebuilds that
observation from rllabel's state, feeds the graph exactly as ML-Agents did, and maps its output back.

The observation (the authors' ``RVOLabelAgent.OBViewportSM``), in the authors' Unity frame (left-handed,
y up; Unity (x, y, z) = MuJoCo (x, z, y)):

* own vector, 16 values: the label's viewport position (u, v, depth / depth_range); the panel's forward
  axis (it looks at the camera: the unit vector from panel to camera); the label's world velocity (x, z)
  over the speed scale; the own object's viewport position relative to the label; the object root's
  forward axis (never rotated: (0, 0, 1)); object velocity minus label velocity over the speed scale.
  ML-Agents stacks the last 3 decisions, oldest first, zeros before an agent's first decision.
* entities, 15 x 11: the other objects and labels nearest to the label on screen (plain Euclidean
  distance in viewport units, no aspect correction), each ``[type (1 object, 0 label), relative viewport
  position (3), forward axis (3), relative velocity (x, z) / speed scale (2), the other end of its leader
  line relative to the label (viewport u, v)]``. An object's forward axis is its heading (the authors turn
  each player to face its velocity; (0, 0, 1) at rest); a label's is its panel's.
* scales: ``depth_range`` = far minus near court depth seen from the camera (court half-sizes 14 x 7 m:
  26.04 - 5 = 21.04 m); the speed scale per axis = label speed cap + the largest object speed along that
  axis in the data set (25 Hz forward differences over every scene, as the authors' loader computes it).

Graph interface (ML-Agents 2.x export): ``obs_0`` [B, 15, 11] is transposed inside the graph, so it is fed
as ``entities.reshape(B, 11, 15).transpose(0, 2, 1)``; an entity whose squares sum below 0.01 is masked;
``deterministic_continuous_actions`` [B, 2] is already clip(x, -3, 3) / 3 and is (Unity z, Unity x) =
(MuJoCo y, MuJoCo x).

File names encode the task each policy was trained under: ``xzH`` label square half-size H m, ``muU`` move
unit U m/s, ``msS`` label speed cap S m/s; the method runs each file under its own settings.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from rllabel.envs.config import DECISION_PERIOD
from rllabel.errors import RLLabelError
from rllabel.profiles import NBA, profile

MODELS_FOLDER = "authors_models"
DEFAULT_MODELS = {
    "nba": "6_NBA_sm_xz1.2_mu3_ms4_sOb_beta1.onnx",
    "stu": "3_STU_sm_xz1.2_mu1.5_ms4_sOB_beta2.onnx",
}
"""The default file per data set: NBA the one the authors' experiment names; STU the STU file with the best
validation objective (OCC + INT + 0.01 DIST_m) on rllabel's STU validation scenes (docs/authors.md)."""
NUM_ENTITIES = 15
ENTITY_DIM = 11
OWN_DIM = 16
STACK = 3
COURT_HALF = (14.0, 7.0)
"""The authors' court half-sizes (Unity x, z), which set the depth range of the observation."""
UNITY_CAMERA = (0.0, 11.0, -12.0)
"""The authors' camera position (Unity frame, relative to the court centre)."""


def depth_range() -> float:
    """maxZInCam - minZInCam of the authors' code: far court corner distance minus near court edge depth."""
    cx, cz = COURT_HALF
    cam = np.array(UNITY_CAMERA)
    near = abs(cam[2] + cz)
    far = float(np.linalg.norm(np.array([cx, 0.0, cz]) - cam))
    return far - near


def speed_scale(scenes, speed_cap: float) -> np.ndarray:
    """[2] (MuJoCo x, y) velocity scale: the label speed cap + the largest |object velocity| per axis.

    The authors' loader takes forward differences of consecutive 25 Hz rows of every track of the data file.
    """
    top = np.zeros(2)
    for sc in scenes:
        both = sc.present[1:] & sc.present[:-1]
        if not both.any():
            continue
        v = (sc.positions[1:] - sc.positions[:-1]) / sc.dt
        top = np.maximum(top, np.abs(v[both]).max(0))
    return speed_cap + top


def task_settings(filename: str) -> dict:
    """The task a file was trained under, from its name: square half-size, move unit and speed cap."""
    name = Path(filename).name
    out = {}
    for key, field in (("xz", "square_half"), ("mu", "move_unit"), ("ms", "speed_cap")):
        m = re.search(rf"_{key}(\d+(?:\.\d+)?)", name)
        if m:
            out[field] = float(m.group(1))
    return out


def models_folder() -> Path:
    """Where the authors' ONNX files are: ``<data root>/authors_models``."""
    from rllabel.data.paths import data_root

    root = data_root()
    if root is None or not (root / MODELS_FOLDER).is_dir():
        raise RLLabelError(
            "the authors' trained policies were not found: they live in <data folder>/authors_models "
            "(set RLLABEL_DATA to a data folder that has them)")
    return root / MODELS_FOLDER


def resolve_model(spec: str | None, dataset: str) -> Path:
    """The ONNX file for ``authors`` (the data set's default) or ``authors=FILE`` (a path or a file name)."""
    if not spec:
        return models_folder() / DEFAULT_MODELS[profile(dataset, default=NBA).key]
    p = Path(spec).expanduser()
    if p.is_file():
        return p
    q = models_folder() / spec
    if q.is_file():
        return q
    raise RLLabelError(f"authors' policy {spec!r} not found (neither a file nor a name in {models_folder()})")


def to_unity(v: np.ndarray) -> np.ndarray:
    """MuJoCo (x, y, z) -> Unity (x, y, z) = MuJoCo (x, z, y)."""
    return v[..., [0, 2, 1]]


def authors_observation(view, layout, scale_speed: np.ndarray, z_range: float):
    """The authors' own vector [B, M, 16] and entity buffer [B, M, 15, 11] for every label of ``view``.

    ``view`` is a :class:`rllabel.envs.world.SceneView`; velocities of the labels are the objects' plus
    their relative velocities (the authors' ``Label.velocity``).
    """
    cam = view.camera
    b, m = view.present.shape
    pres = view.present
    obj3 = np.concatenate([view.object_pos, np.full((b, m, 1), layout.collider_center_z)], -1)
    lab3 = np.concatenate([view.object_pos + view.offsets, np.full((b, m, 1), layout.label_height)], -1)
    uv_o, d_o = cam.project(obj3)
    uv_l, d_l = cam.project(lab3)
    vp_o = np.concatenate([uv_o, (d_o / z_range)[..., None]], -1)  # [B, M, 3]
    vp_l = np.concatenate([uv_l, (d_l / z_range)[..., None]], -1)
    to_cam = cam.pos[:, None, :] - lab3
    panel_fwd = to_unity(to_cam / np.linalg.norm(to_cam, axis=-1, keepdims=True))
    v_obj = view.object_vel
    v_lab = v_obj + view.rel_vel
    sv_obj, sv_lab = v_obj / scale_speed, v_lab / scale_speed  # MuJoCo (x, y) = Unity (x, z)
    speed = np.linalg.norm(v_obj, axis=-1, keepdims=True)
    heading = np.where(speed > 0, v_obj / np.maximum(speed, 1e-12), 0.0)
    obj_fwd = np.stack([heading[..., 0], np.zeros((b, m)), heading[..., 1]], -1)
    obj_fwd[..., 2] = np.where(speed[..., 0] > 0, obj_fwd[..., 2], 1.0)  # at rest: Unity keeps (0, 0, 1)
    root_fwd = np.broadcast_to(np.array([0.0, 0.0, 1.0]), (b, m, 3))
    own = np.concatenate([vp_l, panel_fwd, sv_lab, vp_o - vp_l, root_fwd, sv_obj - sv_lab], -1) * pres[..., None]

    # Candidates: objects 0..M-1 then labels M..2M-1 (the authors list each other's object, then its label).
    is_obj = np.concatenate([np.ones((b, m)), np.zeros((b, m))], 1)
    c_vp = np.concatenate([vp_o, vp_l], 1)
    c_fwd = np.concatenate([obj_fwd, panel_fwd], 1)
    c_vel = np.concatenate([sv_obj, sv_lab], 1)
    c_end = np.concatenate([uv_l, uv_o], 1)  # the other end of the candidate's leader line
    c_pres = np.concatenate([pres, pres], 1)
    d2 = ((c_vp[:, None, :, :2] - vp_l[:, :, None, :2]) ** 2).sum(-1)  # [B, M, 2M]
    eye = np.eye(m, dtype=bool)
    valid = c_pres[:, None, :] & pres[:, :, None] & ~np.concatenate([eye, eye], 1)[None]
    # Interleave object j and label j so that equal distances keep the authors' order (stable sort).
    inter = np.stack([np.arange(m), np.arange(m) + m], 1).ravel()
    key = np.where(valid, d2, np.inf)[..., inter]
    order = inter[np.argsort(key, axis=-1, kind="stable")[..., :NUM_ENTITIES]]  # [B, M, K]
    k = order.shape[-1]
    bi = np.arange(b)[:, None, None]
    ok = np.isfinite(np.take_along_axis(np.where(valid, d2, np.inf), order, -1))
    ent = np.concatenate([
        is_obj[bi, order][..., None],
        c_vp[bi, order] - vp_l[:, :, None, :],
        c_fwd[bi, order],
        c_vel[bi, order] - sv_lab[:, :, None, :],
        c_end[bi, order] - uv_l[:, :, None, :],
    ], -1) * ok[..., None]
    if k < NUM_ENTITIES:
        ent = np.concatenate([ent, np.zeros((b, m, NUM_ENTITIES - k, ENTITY_DIM))], 2)
    return own, ent


class AuthorsPolicy:
    """One of the authors' ONNX policies, acting every decision on the authors' observation.

    ``env_overrides`` carry the task the file was trained under (square, move unit, speed cap), which the
    harness applies to the simulation this method runs in.
    """

    output = "action"
    control_period = DECISION_PERIOD
    square_half = None

    def __init__(self, path, config, scenes, name: str = "authors"):
        import onnxruntime as ort

        p = Path(path)
        if not p.is_file():
            raise RLLabelError(f"authors' policy file {path} does not exist")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.log_severity_level = 3
        try:
            self.session = ort.InferenceSession(str(p), opts, providers=["CPUExecutionProvider"])
        except Exception as err:
            raise RLLabelError(f"{path} cannot be loaded by onnxruntime ({type(err).__name__})") from None
        inputs = {i.name: i.shape for i in self.session.get_inputs()}
        if list(inputs.get("obs_0", []))[1:] != [NUM_ENTITIES, ENTITY_DIM] or list(inputs.get("obs_1", []))[1:] != [OWN_DIM * STACK]:
            raise RLLabelError(f"{path} is not one of the authors' RL-Label policies (inputs {inputs})")
        self.name, self.path = name, str(p)
        settings = task_settings(p.name)
        layout = replace(config.layout, **{k: v for k, v in settings.items() if k in ("square_half", "speed_cap")})
        self.env_overrides = {"layout": layout}
        if "move_unit" in settings:
            self.env_overrides["move_unit"] = settings["move_unit"]
        self.layout = layout
        self.scale_speed = speed_scale(scenes, layout.speed_cap)
        self.z_range = depth_range()
        self.stack = None
        self.was_present = None

    def reset(self, num_envs: int, num_slots: int) -> None:
        self.stack = np.zeros((num_envs, num_slots, STACK, OWN_DIM), np.float32)
        self.was_present = np.zeros((num_envs, num_slots), bool)
        self.occupant = None

    def bind(self, world) -> None:
        """Read slot occupants from the world, so a label whose slot changes object starts a fresh stack."""
        self.world = world

    def __call__(self, obs, view) -> np.ndarray:
        own, ent = authors_observation(view, self.layout, self.scale_speed, self.z_range)
        b, m = view.present.shape
        fresh = view.present & ~self.was_present
        world = getattr(self, "world", None)
        if world is not None:
            occ = world.bank.occupant[world.scene_of, world.k]
            if self.occupant is not None:
                fresh |= view.present & (occ != self.occupant)
            self.occupant = occ
        self.stack[fresh] = 0.0
        self.stack[:, :, :-1] = self.stack[:, :, 1:]
        self.stack[:, :, -1] = own
        self.was_present = view.present.copy()
        idx = np.nonzero(view.controlled)
        actions = np.zeros((b, m, 2))
        if idx[0].size:
            e = ent[idx].astype(np.float32)  # [n, 15, 11] in the authors' order
            feed = {"obs_0": np.ascontiguousarray(e.reshape(-1, ENTITY_DIM, NUM_ENTITIES).transpose(0, 2, 1)),
                    "obs_1": self.stack[idx].reshape(-1, OWN_DIM * STACK)}
            out = self.session.run(["deterministic_continuous_actions"], feed)[0]
            actions[idx] = out[:, ::-1]  # (Unity z, Unity x) -> (MuJoCo x, MuJoCo y)
        return actions
