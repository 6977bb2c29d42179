"""Built-in synthetic scenes: deterministic stand-ins for the public data sets.

Why they exist: the real trajectories may not be redistributed with the code, so a user without the data folder
(and every unit test or benchmark that needs N objects the data sets do not have, e.g. 200) still gets scenes with
the same shape and roughly the same statistics as the paper's. They are generated from a seed with numpy's PCG64,
so the same call gives the same scenes on every machine.

* :func:`synthetic_court`: 10 players on a 28 x 15 m court, 376 frames at 25 Hz. The players follow a damped
  random walk (an Ornstein-Uhlenbeck velocity) pulled towards a shared focus that switches between the two halves
  of the court, like play moving from one basket to the other, and kept inside the court by soft walls.
  Measured over the 26 default scenes: 10 objects, 1.88 m/s, 28.21 m per scene (NBA: 10, 1.88, 28.19).
* :func:`synthetic_campus`: pedestrians who enter a 27 x 14 m area at its edges, walk with small wiggles through a
  gently bent path to another edge (one in ten walks starts or ends at a doorway inside the area) and leave.
  Measured over the 26 default scenes: avg max 19.73 present at once, 1.28 m/s, 9.91 m per scene (STU: 20,
  1.29, 9.82).
* :func:`synthetic_scene`: the court model for any number of objects, optionally with objects entering and leaving.
"""

from __future__ import annotations

import numpy as np

from rllabel.data.scenes import SCENE_DT, SCENE_FRAMES
from rllabel.data.trajectories import Trajectories

COURT_SIZE = (28.0, 15.0)
"""Metres (x, y) of the synthetic court, centred on the origin (an NBA court is 28.65 x 15.24 m)."""
CAMPUS_SIZE = (27.0, 14.0)
"""Metres (x, y) of the synthetic campus, centred on the origin (the UCY view at the RL-Label scale is 27 x 14.4 m)."""

_COURT_SPEED = 1.82  # m/s target of the OU velocity; the focus pull and walls bring the measured mean to ~1.88
_CORRELATION_S = 1.2  # seconds over which a player's velocity decorrelates
_WALL_MARGIN = 1.5  # metres from the edge where the soft wall starts to push back
_WALL_GAIN = 6.0  # 1/s^2 per metre inside the margin
_FOCUS_GAIN = 0.08  # 1/s^2: pull towards the focus + own offset
_FOCUS_SWITCH_S = 10.0  # mean seconds between changes of the half in play


def synthetic_scene(num_objects: int, num_frames: int = SCENE_FRAMES, seed: int = 0, *, dt: float = SCENE_DT,
                    size: tuple[float, float] = COURT_SIZE, mean_speed: float = _COURT_SPEED,
                    enter_leave: bool = False, focus_switch_s: float = _FOCUS_SWITCH_S) -> Trajectories:
    """One court-like scene of ``num_objects`` objects moving smoothly inside a ``size`` rectangle.

    Args:
        num_objects: Number of objects (any N >= 1, e.g. 200 for benchmarks).
        num_frames: Frames (>= 2).
        seed: Seed; the same arguments always give the same scene.
        dt: Seconds per frame.
        size: Width and depth of the area in metres, centred on the origin.
        mean_speed: Target mean speed in m/s (the measured mean is within a few per cent of it).
        enter_leave: If True, about half of the objects are present for one random contiguous stretch only (at
            least a quarter of the scene), to exercise presence masks; otherwise all are present throughout.
        focus_switch_s: Mean seconds between switches of the half in play (``rllabel.data.procedural`` varies it).

    Returns:
        Trajectories with ids ``obj_<n>`` and ``source`` naming the generator and its arguments.
    """
    if num_objects < 1 or num_frames < 2:
        from rllabel.errors import DataError

        raise DataError(f"synthetic_scene needs num_objects >= 1 and num_frames >= 2, got {num_objects}, {num_frames}")
    rng = np.random.default_rng(seed)
    half = np.asarray(size, dtype=np.float64) / 2
    # Per-axis stationary velocity std of the OU process: a 2D isotropic Gaussian has mean norm std * sqrt(pi/2).
    std = mean_speed / np.sqrt(np.pi / 2)
    decay = np.exp(-dt / _CORRELATION_S)
    kick = std * np.sqrt(1 - decay**2)
    pos = rng.uniform(-half * 0.8, half * 0.8, size=(num_objects, 2))
    vel = rng.normal(0.0, std, size=(num_objects, 2))
    offset = rng.uniform(-half * np.array([0.4, 0.8]), half * np.array([0.4, 0.8]), size=(num_objects, 2))
    side = rng.choice([-1.0, 1.0])
    focus = np.array([side * half[0] / 2, 0.0])
    switch_p = dt / focus_switch_s
    positions = np.empty((num_frames, num_objects, 2))
    for t in range(num_frames):
        positions[t] = pos
        if rng.random() < switch_p:
            side = -side
        focus[0] += np.clip(side * half[0] / 2 - focus[0], -4.0 * dt, 4.0 * dt)  # the play crosses at ~4 m/s
        inside = np.maximum(0.0, _WALL_MARGIN - (half - np.abs(pos)))  # metres into the wall margin, per axis
        acc = -np.sign(pos) * _WALL_GAIN * inside + _FOCUS_GAIN * (focus + offset - pos)
        vel = decay * vel + kick * rng.standard_normal((num_objects, 2)) + acc * dt
        pos = np.clip(pos + vel * dt, -half, half)
    present = np.ones((num_frames, num_objects), dtype=bool)
    if enter_leave:
        partial = rng.random(num_objects) < 0.5
        partial[0] = False  # keep one object present throughout so no frame is empty
        min_len = max(2, num_frames // 4)
        for n in np.flatnonzero(partial):
            length = int(rng.integers(min_len, num_frames + 1))
            start = int(rng.integers(0, num_frames - length + 1))
            present[:, n] = False
            present[start : start + length, n] = True
        positions = np.where(present[..., None], positions, 0.0)
    return Trajectories(
        positions=positions, present=present, dt=dt, ids=tuple(f"obj_{n}" for n in range(num_objects)),
        source=f"synthetic_scene(num_objects={num_objects}, num_frames={num_frames}, seed={seed})",
        meta={"synthetic": True, "seed": seed, "size": tuple(size)},
    )


def synthetic_court(num_scenes: int = 26, seed: int = 0) -> list[Trajectories]:
    """``num_scenes`` basketball-like scenes: 10 players, 376 frames (15.04 s) at 25 Hz, on a 28 x 15 m court.

    Players 0-4 are team ``A`` and 5-9 team ``B`` so that code that colours by team has something to show.
    """
    scenes = []
    for k in range(num_scenes):
        sc = synthetic_scene(10, SCENE_FRAMES, seed=_subseed(seed, k), size=COURT_SIZE)
        scenes.append(Trajectories(
            positions=sc.positions, present=sc.present, dt=sc.dt, ids=tuple(f"player_{n}" for n in range(10)),
            teams=("A",) * 5 + ("B",) * 5, source=f"synthetic_court(seed={seed})#scene{k}",
            meta={"synthetic": True, "seed": seed, "scene": k},
        ))
    return scenes


_CAMPUS_RATE = 1.0  # pedestrians entering per second
_CAMPUS_WARMUP_S = 30.0  # simulated before the scene starts so that it opens with people already walking
_CAMPUS_SPEED = (1.27, 0.2)  # mean and std of a pedestrian's walking speed, m/s
_CAMPUS_WIGGLE = 0.08  # metres of lateral sway
_CAMPUS_DETOUR = 4.0  # metres (std) by which the path's waypoint leaves the straight line
_CAMPUS_DOOR_P = 0.1  # probability that a walk starts (or, as often, ends) at a doorway inside the area


def synthetic_campus(num_scenes: int = 26, seed: int = 0) -> list[Trajectories]:
    """``num_scenes`` campus-like scenes: pedestrians entering and leaving a 27 x 14 m area, 376 frames at 25 Hz.

    Each pedestrian enters at a random point of the area's edge, walks at its own speed (about 1.27 +- 0.2 m/s)
    along a gently bent path to a random point on another edge, swaying slightly, and leaves. Arrivals are a
    Poisson process; the first 30 s are simulated but not kept, so scenes start populated.
    """
    return [_campus_scene(_subseed(seed, k), f"synthetic_campus(seed={seed})#scene{k}", k)
            for k in range(num_scenes)]


def _campus_scene(seed: int, source: str, k: int) -> Trajectories:
    rng = np.random.default_rng(seed)
    half = np.asarray(CAMPUS_SIZE) / 2
    horizon = _CAMPUS_WARMUP_S + (SCENE_FRAMES - 1) * SCENE_DT
    count = rng.poisson(_CAMPUS_RATE * horizon)
    t_enter = np.sort(rng.uniform(0.0, horizon, count)) - _CAMPUS_WARMUP_S
    times = np.arange(SCENE_FRAMES) * SCENE_DT
    tracks, present_cols = [], []
    for n in range(count):
        a, b = walk_ends(rng, half)
        w = np.clip((a + b) / 2 + rng.normal(0.0, _CAMPUS_DETOUR, 2), -half * 0.9, half * 0.9)  # a gentle bend
        speed = float(np.clip(rng.normal(*_CAMPUS_SPEED), 0.6, 2.2))
        legs = np.array([np.linalg.norm(w - a), np.linalg.norm(b - w)])
        s = (times - t_enter[n]) * speed  # arc length walked at each scene time
        inside = (s >= 0) & (s <= legs.sum())
        if not inside.any():
            continue
        s = np.clip(s, 0.0, legs.sum())
        first = s <= legs[0]
        pos = np.where(first[:, None], a + (w - a) * (s / max(legs[0], 1e-9))[:, None],
                       w + (b - w) * ((s - legs[0]) / max(legs[1], 1e-9))[:, None])
        direction = np.where(first[:, None], (w - a) / max(legs[0], 1e-9), (b - w) / max(legs[1], 1e-9))
        normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
        phase = rng.uniform(0, 2 * np.pi)
        sway = _CAMPUS_WIGGLE * np.sin(2 * np.pi * s / 1.4 + phase)  # one sway per ~2 steps of 0.7 m
        tracks.append(np.where(inside[:, None], np.clip(pos + sway[:, None] * normal, -half, half), 0.0))
        present_cols.append(inside)
    positions = np.stack(tracks, axis=1)
    present = np.stack(present_cols, axis=1)
    return Trajectories(
        positions=positions, present=present, dt=SCENE_DT, ids=tuple(f"ped_{n}" for n in range(len(tracks))),
        source=source, meta={"synthetic": True, "seed": seed, "scene": k},
    )


def walk_ends(rng: np.random.Generator, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where a walk starts and ends: two different edges of the area, or now and then a doorway inside it (a
    building entrance)."""
    a_side, b_side = rng.choice(4, size=2, replace=False)
    a, b = _edge_point(rng, a_side, half), _edge_point(rng, b_side, half)
    if rng.random() < _CAMPUS_DOOR_P:
        a = rng.uniform(-half * 0.8, half * 0.8)
    elif rng.random() < _CAMPUS_DOOR_P / (1 - _CAMPUS_DOOR_P):
        b = rng.uniform(-half * 0.8, half * 0.8)
    return a, b


def _edge_point(rng: np.random.Generator, side: int, half: np.ndarray) -> np.ndarray:
    """A uniform point on one edge of the centred rectangle: 0 left, 1 right, 2 bottom, 3 top."""
    if side < 2:
        return np.array([(-1.0 if side == 0 else 1.0) * half[0], rng.uniform(-half[1], half[1])])
    return np.array([rng.uniform(-half[0], half[0]), (-1.0 if side == 2 else 1.0) * half[1]])


def _subseed(seed: int, k: int) -> int:
    """Independent, reproducible seed for scene ``k`` (so scene k does not change when num_scenes does)."""
    return int(np.random.SeedSequence([seed, k]).generate_state(1)[0])
