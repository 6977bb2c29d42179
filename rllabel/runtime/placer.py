"""``LabelPlacer``: the trained placement policy as a per-frame library call (numpy + onnxruntime only).

An application calls :meth:`LabelPlacer.update` once per rendered frame with the objects it tracks (ids,
positions, velocities), its camera and the frame's time step, and draws the returned label positions and
leader lines. The placer reproduces the environment the policy was trained in:

* **Clocks.** The environment decides every 0.1 s (5 physics steps of 0.02 s); apps render at 60-90 Hz.
  The placer accumulates app time on a fixed 0.02 s physics clock: every physics step that has begun by
  the frame's time is integrated, a policy decision is taken when a step index is a multiple of 5, and the
  label offset shown is interpolated linearly between the physics steps around the frame's time. The
  decision reads the objects and camera of the frame on which its time is reached (at most one app frame
  late; exact when frames fall on the 0.02 s grid, as a recorded rollout does).
* **Dynamics.** The environment's MuJoCo label dynamics, in numpy (:mod:`rllabel.runtime.dynamics`):
  impulse on the decision's first physics step, speed cap folded into it, implicit-Euler drag, square clamp.
* **Observations.** The environment's own observation builder (``rllabel.envs.observations``): ray-space
  self vector stacked over the last ``frame_stack`` decisions, and the K nearest labels and objects.
* **Appearing and vanishing objects**, as the environment handles its slots: a new id starts with its
  label above the object at rest and its frame stack filled with its first observation at the next
  decision. An id missing from a frame is hidden; its label keeps integrating and is dropped at the next
  decision if the id is still missing then (so a one-frame tracking dropout between decisions does not
  restart the label, exactly as the environment keeps a slot through a mid-decision gap).

Everything is in the environment's frame (MuJoCo: right-handed, z up, metres; see
:mod:`rllabel.runtime.conventions` for Unity and WebXR).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Hashable, Sequence

import numpy as np

from rllabel.envs.config import LabelEnvConfig, env_config
from rllabel.errors import RLLabelError
from rllabel.envs.observations import SELF_DIM, build_observation, screen_extents
from rllabel.geometry.camera import DEFAULT_FOVY, DEFAULT_POS, SCREEN_H, SCREEN_W, Camera, head_rotation
from rllabel.geometry.occlusion import Projected
from rllabel.runtime.dynamics import impulse_force, substep
from rllabel.runtime.errors import PlacerInputError

TIME_EPS = 1e-9
"""Seconds of slack when comparing the app clock with physics-step times (float accumulation of dt)."""
MAX_COORDINATE = 1e6
"""Largest accepted |coordinate| (m) or |velocity| (m/s): beyond it the input is bad, not a scene."""
INVALID_MODES = ("raise", "drop")
NON_REAL_KINDS = {"b": "booleans", "c": "complex numbers", "O": "Python objects", "U": "text", "S": "bytes",
                  "V": "raw records", "M": "dates", "m": "time spans"}
"""numpy dtype kinds that positions and velocities refuse, with the words an error uses for them."""


@dataclass
class Placement:
    """Where to draw each label this frame, in the order of the ids given to :meth:`LabelPlacer.update`."""

    ids: list
    """The objects' ids (invalid objects removed under ``invalid='drop'``)."""
    label_pos: np.ndarray
    """[N, 3] world position of each label panel's centre."""
    offsets: np.ndarray
    """[N, 2] horizontal offset of each label from the point above its object (within the square)."""
    leader_object_end: np.ndarray
    """[N, 3] object end of the leader line: the top of the object's box (as the MuJoCo scene draws it)."""
    leader_label_end: np.ndarray
    """[N, 3] label end of the leader line: the bottom centre of the panel."""
    label_uv: np.ndarray
    """[N, 2] normalised screen position of each panel centre (u right, v up, in [0, 1] when on screen)."""
    decided: bool = False
    """A policy decision was taken during this frame."""
    time: float = 0.0
    """The placer's clock (s since the first frame, after any ``max_frame_dt`` clamping)."""
    dropped: list = field(default_factory=list)
    """Ids ignored this frame because their input was not finite (``invalid='drop'`` only)."""

    def __len__(self) -> int:
        return len(self.ids)


PolicyFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class LabelPlacer:
    """Per-frame label placement with a policy exported by ``rllabel export``.

    Args:
        policy: path of the ``.onnx`` file, an :class:`~rllabel.runtime.policy.OnnxPolicy`, or any callable
            ``(own [N, F] float32, neighbours [N, K, 13] float32, mask [N, K] bool) -> actions [N, 2]``.
        config: the task settings; by default those stored in the ONNX file (for a plain callable, the NBA
            defaults of ``rllabel.envs.config.env_config``).
        fovy, width, height: camera intrinsics (vertical field of view in degrees, image size in pixels; the
            policy was trained at 60 degrees and 16:9). Can be changed per frame with ``intrinsics=``.
        threads: onnxruntime threads (1 is fastest for placement-sized batches).
        max_frame_dt: longest time step taken from one frame (s); longer gaps (an app stalled, a breakpoint)
            advance the placer by this much only, instead of replaying seconds of decisions on stale input.
        invalid: what a non-finite object position or velocity does: 'raise' (default) raises
            :class:`PlacerInputError`; 'drop' ignores that object for the frame (as if it were not tracked:
            its id is reported in :attr:`Placement.dropped`).
        frame, aim_point: the camera the policy observes through (``ObservationConfig.frame``; by default the
            config's). 'view' is the viewer's head; 'aim' is a level camera at the viewer's eye looking at
            ``aim_point`` (world metres, z up: e.g. the middle of the court), so the labels do not rearrange
            when the user only turns the head. ``aim_point`` alone keeps the frame and moves the point.
    """

    def __init__(self, policy: "str | PolicyFn", *, config: LabelEnvConfig | None = None, fovy: float = DEFAULT_FOVY,
                 width: int = SCREEN_W, height: int = SCREEN_H, threads: int = 1, max_frame_dt: float = 0.25,
                 invalid: str = "raise", frame: str | None = None, aim_point=None):
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise PlacerInputError(f"threads must be a whole number >= 1, got {threads!r}")
        if isinstance(policy, (str,)) or hasattr(policy, "__fspath__"):
            from rllabel.runtime.policy import OnnxPolicy

            policy = OnnxPolicy(policy, threads=threads)
        if not callable(policy):
            raise PlacerInputError("policy must be an ONNX file path or a callable (own, neighbours, mask) -> actions")
        if invalid not in INVALID_MODES:
            raise PlacerInputError(f"invalid must be one of {INVALID_MODES}, got {invalid!r}")
        if not (math.isfinite(max_frame_dt) and max_frame_dt > 0):
            raise PlacerInputError(f"max_frame_dt must be a positive number of seconds, got {max_frame_dt!r}")
        self.policy = policy
        self.config = config or getattr(policy, "config", None) or env_config("nba")
        if frame is not None or aim_point is not None:
            oc = self.config.observation
            point = oc.aim_point
            if aim_point is not None:
                if np.shape(aim_point) not in ((2,), (3,)):
                    raise PlacerInputError(f"aim_point must be a world point (x, y[, z]) in metres, got shape {np.shape(aim_point)}")
                point = _as_points(np.atleast_2d(aim_point), 1, "aim_point")[0]
            try:
                oc = replace(oc, frame=oc.frame if frame is None else frame, aim_point=tuple(float(v) for v in point))
            except RLLabelError as err:
                raise PlacerInputError(str(err)) from None
            self.config = replace(self.config, observation=oc)
        self.max_frame_dt = float(max_frame_dt)
        self.invalid = invalid
        self._intrinsics = _check_intrinsics((fovy, width, height))
        self._camera = Camera(np.array([DEFAULT_POS]), head_rotation(0.0, 45.0)[None].copy(), *self._intrinsics)
        self._check_aim(self._camera.pos[0])
        self.reset()

    # --- state ---------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget every label and restart the clock (the next frame is a first frame)."""
        fs = self.config.observation.frame_stack
        self._ids: list = []
        self._index: dict = {}
        self._q0 = np.zeros((0, 2))  # offsets at the previous physics step
        self._q1 = np.zeros((0, 2))  # offsets at the current physics step (time sub * dt)
        self._v1 = np.zeros((0, 2))  # relative velocities at the current physics step
        self._hist = np.zeros((0, fs, SELF_DIM), np.float32)
        self._fresh = np.zeros(0, bool)  # frame stack still to be filled at the next decision
        self._last_pos = np.zeros((0, 3))  # last given position (for velocity estimates)
        self._last_vel = np.zeros((0, 3))
        self._last_t = np.zeros(0)  # placer time of the last given position
        self._time = 0.0
        self._sub = 0
        self._started = False

    @property
    def time(self) -> float:
        return self._time

    @property
    def num_labels(self) -> int:
        """Labels held, including hidden ones (ids missing since the last decision)."""
        return len(self._ids)

    # --- the per-frame call --------------------------------------------------------------------------
    def update(self, ids: Sequence[Hashable], positions, velocities=None, camera=None, dt: float = 0.0,
               intrinsics=None) -> Placement:
        """Advance by ``dt`` seconds and place the labels of the objects given for this frame.

        Args:
            ids: one hashable id per object (ints or strings), unique within the frame; an id keeps its
                label across frames.
            positions: [N, 2] ground positions (x, y) or [N, 3] positions of the objects' base (x, y, z),
                metres, at this frame's time.
            velocities: [N, 2] or [N, 3] object velocities (m/s). If None, estimated by a backward
                difference from the previous frame (zero for a new id); the policy was trained on
                forward differences of the recorded trajectories, so tracked velocities are better.
            camera: the camera this frame: a 4 x 4 world-from-camera pose matrix, a (position [3],
                rotation [3, 3]) pair (rotation columns: right, up, back), or None to keep the last one
                (initially the authors' camera). A rotation with some scale is orthonormalised; a singular
                or mirrored one raises :class:`PlacerInputError`.
            dt: seconds since the previous frame (ignored on the first frame, which starts the clock).
            intrinsics: optional (fovy degrees, width px, height px) from this frame on.

        Returns:
            a :class:`Placement` (empty when no objects are given; the held labels are then hidden and
            dropped at the next decision).
        """
        ids, pos, vel, dropped = self._check_objects(ids, positions, velocities)
        dt = _check_dt(dt)
        if intrinsics is not None:
            self._intrinsics = _check_intrinsics(intrinsics)
        if camera is not None or intrinsics is not None:
            pos_c, rot_c = (self._camera.pos[0], self._camera.rot[0]) if camera is None else _check_camera(camera)
            self._check_aim(pos_c)
            self._camera = Camera(pos_c[None], rot_c[None], *self._intrinsics)

        if self._started:
            self._time += min(dt, self.max_frame_dt)
        self._started = True
        rows = self._rows_for(ids)
        if vel is None:
            vel = self._estimate_velocities(rows, pos)
        self._last_pos[rows] = pos
        self._last_vel[rows] = vel
        self._last_t[rows] = self._time
        shown = np.zeros(len(self._ids), bool)
        shown[rows] = True
        lay = self.config.layout
        h = lay.physics_dt
        steps = self.config.physics_steps_per_decision
        decided = False
        while self._sub * h <= self._time + TIME_EPS:
            force = None
            if self._sub % steps == 0:
                rows, shown = self._drop_hidden(rows, shown)
                force = self._decide(rows, pos, vel)
                decided = True
            self._q0 = self._q1
            self._q1, self._v1 = substep(self._q1, self._v1, force, lay)
            self._sub += 1
        alpha = min(max((self._time - (self._sub - 1) * h) / h, 0.0), 1.0)
        off = self._q0[rows] + alpha * (self._q1[rows] - self._q0[rows])
        return self._placement(ids, pos, off, decided, dropped)

    # --- helpers -------------------------------------------------------------------------------------
    def _rows_for(self, ids: list) -> np.ndarray:
        """State rows of this frame's ids, in input order; new ids get fresh rows (label at rest above)."""
        index = self._index
        rows = np.fromiter((index.get(i, -1) for i in ids), np.int64, len(ids))
        new = np.flatnonzero(rows < 0)
        if new.size:
            start = len(self._ids)
            for j, r in zip(new, range(start, start + new.size)):
                index[ids[j]] = r
                self._ids.append(ids[j])
            rows[new] = np.arange(start, start + new.size)
            z2, z3 = np.zeros((new.size, 2)), np.zeros((new.size, 3))
            self._q0 = np.concatenate([self._q0, z2])
            self._q1 = np.concatenate([self._q1, z2])
            self._v1 = np.concatenate([self._v1, z2])
            self._hist = np.concatenate([self._hist, np.zeros((new.size,) + self._hist.shape[1:], np.float32)])
            self._fresh = np.concatenate([self._fresh, np.ones(new.size, bool)])
            self._last_pos = np.concatenate([self._last_pos, np.full((new.size, 3), np.nan)])
            self._last_vel = np.concatenate([self._last_vel, z3])
            self._last_t = np.concatenate([self._last_t, np.zeros(new.size)])
        return rows

    def _drop_hidden(self, rows: np.ndarray, shown: np.ndarray):
        """At a decision, forget labels whose object is missing (the environment resets such slots)."""
        if shown.all():
            return rows, shown
        keep = np.flatnonzero(shown)
        remap = np.full(len(self._ids), -1, np.int64)
        remap[keep] = np.arange(keep.size)
        self._ids = [self._ids[k] for k in keep]
        self._index = {i: r for r, i in enumerate(self._ids)}
        for name in ("_q0", "_q1", "_v1", "_hist", "_fresh", "_last_pos", "_last_vel", "_last_t"):
            setattr(self, name, getattr(self, name)[keep])
        return remap[rows], np.ones(keep.size, bool)

    def _estimate_velocities(self, rows: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """Backward difference to each id's last position (its last estimate if no time has passed)."""
        last = self._last_pos[rows]
        gap = self._time - self._last_t[rows]
        seen = np.isfinite(last).all(-1)
        moved = seen & (gap > TIME_EPS)
        diff = (pos - np.where(seen[:, None], last, 0.0)) / np.where(moved, gap, 1.0)[:, None]
        return np.where(moved[:, None], diff, np.where(seen[:, None], self._last_vel[rows], 0.0))

    def _check_aim(self, camera_pos: np.ndarray) -> None:
        """An aim frame needs a direction to look: its point must not be where the camera stands."""
        oc = self.config.observation
        if oc.frame == "aim" and np.linalg.norm(np.asarray(oc.aim_point) - camera_pos) < 1e-6:
            raise PlacerInputError(f"the aim point {oc.aim_point} is where the camera is: it gives the aim frame "
                                   "no direction to look (LabelPlacer(aim_point=...) is a point in the scene)")

    def _policy_camera(self) -> Camera:
        """The camera the policy observes through: the viewer's, or level towards the aim point."""
        oc = self.config.observation
        return self._camera.aimed_at(oc.aim_point) if oc.frame == "aim" else self._camera

    def _project(self, pos: np.ndarray, off: np.ndarray, camera: Camera | None = None) -> tuple[np.ndarray, Projected]:
        """Label centres [1, N, 3] and the camera-space quantities of labels and objects (as project_state)
        seen by ``camera`` (the viewer's by default)."""
        lay = self.config.layout
        label3 = np.concatenate([pos[:, :2] + off, pos[:, 2:] + lay.label_height], -1)[None]
        obj3 = np.concatenate([pos[:, :2], pos[:, 2:] + lay.collider_center_z], -1)[None]
        n = pos.shape[0]
        both = (camera or self._camera).to_camera(np.concatenate([label3, obj3], 1))
        depth = np.maximum(-both[..., 2], 1e-6)
        tan = both[..., :2] / depth[..., None]
        return label3, Projected(both[:, :n], depth[:, :n], tan[:, :n], both[:, n:], depth[:, n:], tan[:, n:])

    def _decide(self, rows: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """One policy decision for the present labels; returns the first physics step's motor force."""
        cfg = self.config
        oc, lay = cfg.observation, cfg.layout
        force = np.zeros_like(self._v1)
        n = rows.size
        if n == 0:
            return force
        cam = self._policy_camera()
        _, proj = self._project(pos, self._q1[rows], cam)
        v_rel = self._v1[rows]
        lvel = vel + np.concatenate([v_rel, np.zeros((n, 1))], -1)
        self_feat, neigh, mask = build_observation(
            cam, proj, lvel[None], vel[None], np.ones((1, n), bool), oc.num_neighbours, oc.depth_scale,
            oc.velocity_scale, lay.panel_facing, screen_extents(lay) if oc.overlap else None, oc.crossing)
        hist = self._hist[rows]
        hist[:, 1:] = hist[:, :-1]
        hist[:, 0] = self_feat[0]
        fresh = self._fresh[rows]
        hist[fresh] = self_feat[0][fresh][:, None, :]
        self._hist[rows] = hist
        self._fresh[rows] = False
        actions = np.asarray(self.policy(hist.reshape(n, -1).astype(np.float32), neigh[0].astype(np.float32),
                                         mask[0]), float)
        if actions.shape != (n, 2):
            raise PlacerInputError(f"the policy returned actions of shape {actions.shape}, expected {(n, 2)}")
        a = np.clip(np.nan_to_num(actions, nan=0.0), -1.0, 1.0)
        delta_v = np.where(np.abs(a) >= cfg.no_move_threshold, a * cfg.move_unit, 0.0)
        force[rows] = impulse_force(v_rel, delta_v, lay)
        return force

    def _placement(self, ids, pos, off, decided, dropped) -> Placement:
        lay = self.config.layout
        label3, _ = self._project(pos, off)
        label3 = label3[0]
        uv, _ = self._camera.project(label3[None])
        obj_top = np.concatenate([pos[:, :2], pos[:, 2:] + lay.object_box[2]], -1)
        anchor = label3 - np.array([0.0, 0.0, lay.panel_height / 2])
        return Placement(list(ids), label3, off, obj_top, anchor, uv[0], decided, self._time, dropped)

    # --- input checks --------------------------------------------------------------------------------
    def _check_objects(self, ids, positions, velocities):
        if isinstance(ids, np.ndarray):
            ids = ids.tolist()
        try:
            ids = list(ids)
        except TypeError:
            raise PlacerInputError(f"ids must be a sequence of hashable ids, got {type(ids).__name__}") from None
        n = len(ids)
        pos = _as_points(positions, n, "positions")
        vel = None if velocities is None else _as_points(velocities, n, "velocities")
        try:
            unique = len(set(ids)) == n
        except TypeError:
            raise PlacerInputError("ids must be hashable (ints or strings)") from None
        if not unique:
            seen, dup = set(), []
            for i in ids:
                (dup.append(i) if i in seen else seen.add(i))
            raise PlacerInputError(f"ids must be unique within a frame; repeated: {dup[:5]}")
        # Non-finite or astronomically far values (1e300 would overflow the projection) are bad input.
        bad = ~(np.isfinite(pos) & (np.abs(pos) <= MAX_COORDINATE)).all(-1)
        if vel is not None:
            bad |= ~(np.isfinite(vel) & (np.abs(vel) <= MAX_COORDINATE)).all(-1)
        dropped: list = []
        if bad.any():
            which = [ids[j] for j in np.flatnonzero(bad)]
            if self.invalid == "raise":
                raise PlacerInputError(f"non-finite or implausible (|x| > {MAX_COORDINATE:g}) position or velocity "
                                       f"for ids {which[:5]}"
                                       f"{' ...' if len(which) > 5 else ''} (use invalid='drop' to skip such objects)")
            dropped = which
            keep = np.flatnonzero(~bad)
            ids = [ids[j] for j in keep]
            pos = pos[keep]
            vel = None if vel is None else vel[keep]
        return ids, pos, vel, dropped


def _as_points(a, n: int, name: str) -> np.ndarray:
    """[N, 2] or [N, 3] floats -> [N, 3] (z = 0 for ground positions).

    Only real numbers are accepted: a float cast would silently read booleans as 0/1 m, drop the imaginary
    part of complex values and parse numeric strings, all of which are an application's bug, not a scene.
    """
    try:
        raw = np.asarray(a)
    except (TypeError, ValueError):
        raise PlacerInputError(f"{name} must be numeric, shape (N, 2) or (N, 3)") from None
    if raw.dtype.kind not in "iuf":
        what = NON_REAL_KINDS.get(raw.dtype.kind, "not real numbers")
        raise PlacerInputError(f"{name} must be numeric (real floats or ints), got dtype {raw.dtype} ({what})")
    arr = raw.astype(float)
    if n == 0 and arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] not in (2, 3) or arr.shape[0] != n:
        raise PlacerInputError(f"{name} must have shape ({n}, 2) or ({n}, 3) for {n} ids, got {arr.shape}")
    return arr if arr.shape[1] == 3 else np.concatenate([arr, np.zeros((n, 1))], 1)


def _check_dt(dt) -> float:
    if isinstance(dt, bool):
        raise PlacerInputError(f"dt must be a number of seconds, got {dt!r}")
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise PlacerInputError(f"dt must be a number of seconds, got {dt!r}") from None
    if not math.isfinite(dt) or dt < 0:
        raise PlacerInputError(f"dt must be a finite, non-negative number of seconds, got {dt!r}")
    return dt


def _check_intrinsics(intr) -> tuple[float, int, int]:
    if any(isinstance(x, bool) for x in intr):
        raise PlacerInputError("intrinsics must be numbers (fovy degrees, width px, height px), not booleans")
    try:
        fovy, w, h = (float(x) for x in intr)
    except (TypeError, ValueError):
        raise PlacerInputError("intrinsics must be (fovy degrees, width px, height px)") from None
    if math.isfinite(w) and math.isfinite(h) and (w != round(w) or h != round(h)):
        raise PlacerInputError(f"the image size must be whole pixels, got {intr[1]!r} x {intr[2]!r}")
    if not (math.isfinite(fovy) and 0 < fovy < 180):
        raise PlacerInputError(f"the vertical field of view must lie in (0, 180) degrees, got {fovy!r}")
    if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
        raise PlacerInputError(f"the image size must be positive, got {w!r} x {h!r}")
    return fovy, int(round(w)), int(round(h))


def _check_camera(camera) -> tuple[np.ndarray, np.ndarray]:
    """(position [3], orthonormal rotation [3, 3]) from a 4 x 4 pose or a (position, rotation) pair."""
    if isinstance(camera, Camera):
        pos, rot = camera.pos[0], camera.rot[0]
    elif isinstance(camera, (tuple, list)) and len(camera) == 2:
        pos, rot = np.asarray(camera[0], float), np.asarray(camera[1], float)
    else:
        m = np.asarray(camera, float)
        if m.shape != (4, 4):
            raise PlacerInputError(f"camera must be a 4 x 4 pose matrix or (position, rotation), got shape {m.shape}")
        if not np.isfinite(m).all():
            raise PlacerInputError("the camera matrix has non-finite entries")
        if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
            raise PlacerInputError(f"the camera matrix is not a rigid pose (last row {m[3].tolist()}, expected [0, 0, 0, 1])")
        pos, rot = m[:3, 3], m[:3, :3]
    if pos.shape != (3,) or rot.shape != (3, 3):
        raise PlacerInputError(f"camera position must have shape (3,) and rotation (3, 3), got {pos.shape} and {rot.shape}")
    if not (np.isfinite(pos).all() and np.isfinite(rot).all()):
        raise PlacerInputError("the camera pose has non-finite entries")
    u, s, vt = np.linalg.svd(rot)
    if s[-1] < 1e-9 * max(s[0], 1e-300):
        raise PlacerInputError("the camera rotation matrix is not invertible (singular); pass a world-from-camera "
                               "rotation with columns right, up, back")
    if np.linalg.det(rot) < 0:
        raise PlacerInputError("the camera rotation is a reflection (determinant < 0); convert a left-handed "
                               "(Unity) camera with rllabel.runtime.conventions.camera_from_unity")
    return pos.copy(), u @ vt  # the nearest rotation: removes scale and small numerical drift
