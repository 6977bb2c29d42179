"""Procedural scenes: a distribution of court-like and crowd-like scenes for training (domain randomisation).

Why: the shipped policies were fitted to 16 train windows of two recordings (plus other windows of the same
recordings) and do not carry to recordings they never saw. Training on scenes drawn from a *distribution* (how
many objects, how fast, how they move, how large the area is) should teach a placer what is common to all of them
rather than the quirks of one game or one square. The source is purely synthetic: it never reads a recording, and
its seeds can never coincide with those of :mod:`rllabel.data.synthetic` or of the unseen suite
(``rllabel/evaluation/suites/unseen.toml``), whose scenes therefore stay unseen.

Every scene draws its own settings from the ranges of :class:`ProceduralParams`:

* ``court`` (NBA-like): 6-14 players, all present, on a court 0.7-1.3 x as wide and as deep as 28 x 15 m, moving
  with the damped random walk of :func:`rllabel.data.synthetic.synthetic_scene` (play that switches halves every
  5-20 s on average) at a mean speed of 1.4-2.4 m/s.
* ``campus`` (STU-like): a crowd crossing an area 0.7-1.3 x as wide and as deep as 27 x 14 m, 5-30 people present
  at once on average (6-50 at the busiest moment, measured below). People enter at an edge (or a doorway inside the
  area), walk at 1.0-1.5 m/s (scene mean, +-0.2 m/s per walk) along a path with 0-3 turns to another edge, and
  leave; up to 60 % of arrivals are groups of 2-4 who walk abreast, and up to 40 % of walks stop once, standing
  still for 2-8 s.

The camera pose is not part of a scene: the environment's ``yaw_range`` / ``pitch_range`` settings
(``rllabel.envs.config``, the training configuration) randomise it per episode and combine with these scenes.

Measured, 64 scenes per kind with the defaults, seed 0 (``scene_stats``; command below), beside Table 1 as
rllabel measures it (``rllabel data stats --dataset nba`` / ``--dataset stu``):

====================  ======  =================  ===============  ==================================
data set              scenes  avg max #objects   avg speed (m/s)  avg moving distance per scene (m)
====================  ======  =================  ===============  ==================================
NBA (rllabel)         26      10.00              1.88             28.19
procedural court      64      10.42              1.97             29.50
STU (rllabel)         26      19.92              1.24             10.60
procedural campus     64      23.66              1.17             8.55
====================  ======  =================  ===============  ==================================

``python -m rllabel.data.procedural`` prints the procedural rows (64 scenes per kind, seed 0). The procedural
campus scenes average 18.0 people present at once (STU: 15.2) and reach 6-50 at their busiest (STU: 9-34); their
average speed counts the frames people stand still. A court wider than 1.21 x lies partly beyond the +-17 m that
``check_motion`` allows a *recorded* court file: these scenes are not files and never pass through it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, replace

import numpy as np

from rllabel.data.registry import KINDS, Dataset
from rllabel.data.scenes import SCENE_DT, SCENE_FRAMES
from rllabel.data.stats import scene_stats
from rllabel.data.synthetic import (
    _CAMPUS_DETOUR, CAMPUS_SIZE, _CAMPUS_WIGGLE, COURT_SIZE, synthetic_scene, walk_ends,
)
from rllabel.data.trajectories import Trajectories
from rllabel.errors import RLLabelError

Range = tuple[float, float]


@dataclass(frozen=True)
class ProceduralParams:
    """The ranges each procedural scene draws its settings from (uniformly, independently per scene).

    Every range is ``(low, high)``, both included. Counts are whole numbers; the rest are floats.
    """

    frames: int = SCENE_FRAMES
    """Frames per scene (376 = 15 s at 25 Hz, like every real scene)."""
    dt: float = SCENE_DT
    """Seconds per frame."""
    extent_scale: Range = (0.7, 1.3)
    """Factor on the base area's width and on its depth (drawn separately): court 28 x 15 m, campus 27 x 14 m."""
    court_objects: tuple[int, int] = (6, 14)
    """Players on the court (all present throughout; NBA has 10)."""
    court_speed: Range = (1.4, 2.4)
    """Mean player speed (m/s; NBA 1.88)."""
    court_switch_s: Range = (5.0, 20.0)
    """Mean seconds between switches of the half in play (the players' shared focus)."""
    campus_objects: Range = (5.0, 30.0)
    """People present at once, on average over the scene (the busiest moment has more; STU averages 15)."""
    campus_speed: Range = (1.0, 1.5)
    """Mean walking speed of the scene (m/s); each walk differs from it by about +-0.2 m/s."""
    campus_group_share: Range = (0.0, 0.6)
    """Probability that an arrival is a group walking together rather than one person."""
    campus_group_size: tuple[int, int] = (2, 4)
    """People in a group."""
    campus_stop_share: Range = (0.0, 0.4)
    """Probability that a walk (of one person or a group) stops once on the way."""
    campus_stop_s: Range = (2.0, 8.0)
    """Seconds a stop lasts (everyone in the group standing still)."""
    campus_turns: tuple[int, int] = (0, 3)
    """Turns of a walk's path between the edge it enters at and the edge it leaves at."""

    def __post_init__(self) -> None:
        _check_params(self)

    @classmethod
    def from_dict(cls, values: dict) -> "ProceduralParams":
        """Parameters from a mapping (a recipe's table): unknown keys are refused, lists become ranges."""
        if not isinstance(values, dict):
            raise RLLabelError(f"procedural scene parameters must be a table of ranges, got {type(values).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        for key in values:
            if key not in names:
                raise RLLabelError(f"unknown procedural scene parameter {key!r}; expected any of {', '.join(names)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


_INT_RANGES = ("court_objects", "campus_group_size", "campus_turns")
_LIMITS = {  # the smallest and largest value each range may take: beyond them a scene stops being plausible
    "extent_scale": (0.1, 3.0), "court_objects": (1, 200), "court_speed": (0.05, 10.0),
    "court_switch_s": (0.5, 1e6), "campus_objects": (0.5, 200.0), "campus_speed": (0.2, 3.0),
    "campus_group_share": (0.0, 1.0), "campus_group_size": (2, 8), "campus_stop_share": (0.0, 1.0),
    "campus_stop_s": (0.0, 60.0), "campus_turns": (0, 10),
}


def _check_params(p: ProceduralParams) -> None:
    """One clear line for the first bad field: a bad range would otherwise surface as NaN positions later."""
    if isinstance(p.frames, bool) or not isinstance(p.frames, int) or p.frames < 2:
        raise RLLabelError(f"procedural scene parameter frames must be a whole number >= 2, got {p.frames!r}")
    if isinstance(p.dt, bool) or not isinstance(p.dt, (int, float)) or not 0 < p.dt <= 1:
        raise RLLabelError(f"procedural scene parameter dt must be in (0, 1] s, got {p.dt!r}")
    for name, (lo_lim, hi_lim) in _LIMITS.items():
        value = getattr(p, name)
        whole = name in _INT_RANGES
        ok_type = (lambda v: isinstance(v, int)) if whole else (lambda v: isinstance(v, (int, float)))
        if not (isinstance(value, tuple) and len(value) == 2 and all(ok_type(v) and not isinstance(v, bool)
                                                                     for v in value)):
            kind = "whole numbers" if whole else "numbers"
            raise RLLabelError(f"procedural scene parameter {name} must be a range [low, high] of two {kind}, "
                               f"got {value!r}")
        if not lo_lim <= value[0] <= value[1] <= hi_lim:
            raise RLLabelError(f"procedural scene parameter {name} = {list(value)} must satisfy "
                               f"{lo_lim:g} <= low <= high <= {hi_lim:g}")


def _as_params(params: ProceduralParams | dict | None) -> ProceduralParams:
    if params is None:
        return ProceduralParams()
    if isinstance(params, ProceduralParams):
        return params
    if isinstance(params, dict):
        return ProceduralParams.from_dict(params)
    raise RLLabelError(f"procedural scene parameters must be a table of ranges, got {type(params).__name__}")


# ----------------------------------------------------------------------------------------------------- scenes

_SEED_TAG = 0x70726F63  # "proc": keeps this source's seed streams apart from every other generator's


def _scene_rng(seed: int, k: int, kind: str) -> np.random.Generator:
    """Scene ``k``'s generator, independent of how many scenes were asked for.

    Why a 128-bit seed with its top bit set: :mod:`rllabel.data.synthetic` and the unseen suite seed their
    scenes with integers below 2**32, so no procedural scene can ever be one of theirs.
    """
    words = np.random.SeedSequence([seed, k, _SEED_TAG, KINDS.index(kind)]).generate_state(4, np.uint32)
    big = sum(int(w) << (32 * i) for i, w in enumerate(words)) | (1 << 127)
    return np.random.default_rng(big)


def _uniform(rng: np.random.Generator, r: Range) -> float:
    return float(rng.uniform(r[0], r[1])) if r[1] > r[0] else float(r[0])


def _whole(rng: np.random.Generator, r: tuple[int, int]) -> int:
    return int(rng.integers(r[0], r[1] + 1))


def procedural_scenes(kind: str, count: int, seed: int,
                      params: ProceduralParams | dict | None = None) -> list[Trajectories]:
    """``count`` procedural scenes of ``kind`` (``court`` or ``campus``), the same for the same ``seed``.

    Scene k depends only on (kind, seed, k, params), never on ``count``. Each scene's ``meta`` records what it
    drew (``meta["drawn"]``: area size, counts, speeds, shares) and, for campus scenes, its groups
    (``meta["groups"]``: tuples of object indices walking together).
    """
    if kind not in KINDS:
        raise RLLabelError(f"unknown procedural scene kind {kind!r}; expected one of {', '.join(KINDS)}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise RLLabelError(f"the number of procedural scenes must be a whole number >= 0, got {count!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise RLLabelError(f"the procedural scene seed must be a whole number >= 0, got {seed!r}")
    p = _as_params(params)
    make = _court_scene if kind == "court" else _campus_scene
    scenes = []
    for k in range(int(count)):
        traj = make(_scene_rng(int(seed), k, kind), p)
        traj.positions.flags.writeable = False  # like the data sets' cached scenes: copy before modifying
        traj.present.flags.writeable = False
        scenes.append(replace(traj, source=f"procedural_scenes({kind!r}, seed={seed})#scene{k}",
                              meta={**traj.meta, "synthetic": True, "procedural": kind, "seed": int(seed),
                                    "scene": k}))
    return scenes


def _size(rng: np.random.Generator, base: tuple[float, float], p: ProceduralParams) -> tuple[float, float]:
    return (base[0] * _uniform(rng, p.extent_scale), base[1] * _uniform(rng, p.extent_scale))


def _court_scene(rng: np.random.Generator, p: ProceduralParams) -> Trajectories:
    """One court: the synthetic court model with its count, speed, rhythm and size drawn from ``p``."""
    size = _size(rng, COURT_SIZE, p)
    n = _whole(rng, p.court_objects)
    speed = _uniform(rng, p.court_speed)
    switch_s = _uniform(rng, p.court_switch_s)
    sub_seed = int(rng.integers(0, 2**63)) | (1 << 64)  # >= 2**64: never a seed synthetic or the suite uses
    make = lambda v: synthetic_scene(n, p.frames, seed=sub_seed, dt=p.dt, size=size, mean_speed=v,
                                     focus_switch_s=switch_s)
    # The walls and the shared focus add speed, more on a small court: one corrective pass (same noise) brings
    # the measured mean speed to within a few per cent of the drawn one.
    sc = make(speed)
    sc = make(speed * speed / scene_stats([sc])["avg_speed"])
    drawn = {"size": size, "objects": n, "speed": speed, "switch_s": switch_s}
    return replace(sc, ids=tuple(f"player_{i}" for i in range(n)),
                   teams=("A",) * ((n + 1) // 2) + ("B",) * (n // 2), meta={"size": size, "drawn": drawn})


# ----------------------------------------------------------------------------------------------------- campus

_GROUP_SPACING = 0.7  # metres between neighbours walking abreast
_TURN_SMOOTH_M = 1.5  # metres of path either side over which a walker's heading (and a group's row) is averaged
_HEADING_STEP_M = 0.05  # metres between the samples of the heading along the path
_MIN_LEG_M = 4.0  # metres of straight-line walk per turn at least
_MAX_TURN_DEG = 100.0  # sharpest turn at a corner of a path
_PATH_TRIES = 8
_WALK_SPEED_STD = 0.2  # m/s, spread of walking speeds about the scene's mean
_WALK_SPEED_LIMITS = (0.5, 2.2)
_PILOT_WALKS = 64  # walks drawn first to learn the mean time a walk stays, which sets the arrival rate
_MAX_WARMUP_S = 120.0


@dataclass(frozen=True)
class _Walk:
    """One arrival: a path (polyline), a speed, an optional stop, and the people who walk it."""

    points: np.ndarray  # [K, 2] corners of the path
    cum: np.ndarray  # [K] arc length at each corner
    speed: float
    stop_at: float  # arc length where the walk stops (inf: no stop)
    stop_s: float
    lateral: np.ndarray  # [M] offsets across the path, one per person
    along: np.ndarray  # [M] offsets along the path (ahead of the walk's reference point)

    @property
    def dwell(self) -> float:
        """Seconds from entering to leaving."""
        return float(self.cum[-1] / self.speed + (self.stop_s if np.isfinite(self.stop_at) else 0.0))


def _draw_walk(rng: np.random.Generator, half: np.ndarray, d: dict, p: ProceduralParams) -> _Walk:
    """One arrival of a scene with draws ``d``: who walks (one person or a group abreast), along which path (from
    an edge or a doorway inside the area to another edge, with up to ``campus_turns`` corners), how fast, and
    where and for how long the walk stops, if it does."""
    a, b = walk_ends(rng, half)
    turns = min(_whole(rng, p.campus_turns), int(np.linalg.norm(b - a) // _MIN_LEG_M))  # no corners on a short cut
    points = _path(rng, a, b, turns, half)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    speed = float(np.clip(rng.normal(d["speed"], _WALK_SPEED_STD), *_WALK_SPEED_LIMITS))
    stops = rng.random() < d["stop_share"]
    stop_at = float(rng.uniform(0.2, 0.8) * cum[-1]) if stops else float("inf")
    stop_s = _uniform(rng, p.campus_stop_s) if stops else 0.0
    m = _whole(rng, p.campus_group_size) if rng.random() < d["group_share"] else 1
    lateral = (np.arange(m) - (m - 1) / 2) * _GROUP_SPACING + rng.normal(0.0, 0.05, m)
    along = rng.normal(0.0, 0.2, m) if m > 1 else np.zeros(1)
    return _Walk(points, cum, speed, stop_at, stop_s, lateral, along)


def _path(rng: np.random.Generator, a: np.ndarray, b: np.ndarray, turns: int, half: np.ndarray) -> np.ndarray:
    """Corners [turns + 2, 2] of a path from ``a`` to ``b``, each inner corner off the straight line by about
    ``_CAMPUS_DETOUR``. Corners are redrawn while one would turn sharper than ``_MAX_TURN_DEG`` (people rarely
    double back, and a group's row cannot swing round a hairpin); after a few tries the walk goes straight."""
    frac = np.arange(1, turns + 1)[:, None] / (turns + 1)
    for _ in range(_PATH_TRIES if turns else 0):
        corners = np.clip(a + (b - a) * frac + rng.normal(0.0, _CAMPUS_DETOUR, (turns, 2)), -half * 0.9, half * 0.9)
        points = np.vstack([a, corners, b])
        legs = np.diff(points, axis=0)
        length = np.linalg.norm(legs, axis=1)
        if (length < 1e-6).any():
            continue
        cos = (legs[1:] * legs[:-1]).sum(1) / (length[1:] * length[:-1])
        if (cos >= np.cos(np.radians(_MAX_TURN_DEG))).all():
            return points
    return np.vstack([a, b])


def _walk_arc(walk: _Walk, tau: np.ndarray) -> np.ndarray:
    """Arc length of the walk's reference point ``tau`` seconds after it entered (constant during the stop)."""
    s = walk.speed * tau
    if np.isfinite(walk.stop_at):
        t_stop = walk.stop_at / walk.speed
        s = np.where(tau < t_stop, s, np.where(tau < t_stop + walk.stop_s, walk.stop_at,
                                               walk.speed * (tau - walk.stop_s)))
    return s


def _at(walk: _Walk, q: np.ndarray) -> np.ndarray:
    """Points of the path at arc lengths ``q`` (clamped to its ends)."""
    return np.stack([np.interp(q, walk.cum, walk.points[:, 0]), np.interp(q, walk.cum, walk.points[:, 1])], axis=-1)


def _heading(walk: _Walk) -> tuple[np.ndarray, np.ndarray]:
    """The walk's heading angle sampled along its path, averaged over ``_TURN_SMOOTH_M`` either side: at a corner
    (even a U-turn) a group's row then swings round over a few metres of walking instead of jumping."""
    grid = np.arange(-_TURN_SMOOTH_M, walk.cum[-1] + _TURN_SMOOTH_M + _HEADING_STEP_M, _HEADING_STEP_M)
    step = np.diff(_at(walk, grid), axis=0)
    moving = np.flatnonzero(np.linalg.norm(step, axis=1) > 1e-12)  # beyond the ends the clamped path stands still
    if len(moving) == 0:
        return grid[:1], np.zeros(1)
    angle = np.unwrap(np.arctan2(step[moving, 1], step[moving, 0]))
    angle = np.interp(np.arange(len(step)), moving, angle)
    width = int(round(_TURN_SMOOTH_M / _HEADING_STEP_M))
    smooth = np.convolve(np.pad(angle, width, mode="edge"), np.full(2 * width + 1, 1 / (2 * width + 1)), "valid")
    return grid[:-1] + _HEADING_STEP_M / 2, smooth


def _walk_tracks(rng: np.random.Generator, walk: _Walk, tau: np.ndarray, half: np.ndarray):
    """Per person of ``walk``: (positions [T, 2], present [T]) at times ``tau`` after the walk entered."""
    ref = _walk_arc(walk, tau)
    grid, heading = _heading(walk)
    out = []
    for lat, along in zip(walk.lateral, walk.along):
        s = ref + along
        s_on = np.clip(s, 0.0, walk.cum[-1])
        angle = np.interp(s_on, grid, heading)
        normal = np.stack([-np.sin(angle), np.cos(angle)], axis=-1)
        sway = _CAMPUS_WIGGLE * np.sin(2 * np.pi * s / 1.4 + rng.uniform(0, 2 * np.pi))  # still while s is
        pos = _at(walk, s_on) + (lat + sway)[:, None] * normal
        # A person is in the scene from the first to the last moment on the path and inside the area (someone at
        # a group's side steps in a little after the path's start point); in between, clipping keeps them in.
        seen = np.flatnonzero((s >= 0) & (s <= walk.cum[-1]) & (np.abs(pos) <= half).all(axis=1))
        inside = np.zeros(len(s), bool)
        if len(seen):
            inside[seen[0]:seen[-1] + 1] = True
        out.append((np.where(inside[:, None], np.clip(pos, -half, half), 0.0), inside))
    return out


def _campus_draws(rng: np.random.Generator, p: ProceduralParams) -> dict:
    size = _size(rng, CAMPUS_SIZE, p)
    return {"size": size, "objects": _uniform(rng, p.campus_objects), "speed": _uniform(rng, p.campus_speed),
            "group_share": _uniform(rng, p.campus_group_share), "stop_share": _uniform(rng, p.campus_stop_share)}


def _campus_scene(rng: np.random.Generator, p: ProceduralParams) -> Trajectories:
    """A crowd whose arrivals (a Poisson process over a warm-up and the scene) keep ``objects`` people present
    on average: the rate is the target over the mean person-seconds a walk stays, learnt from pilot walks."""
    d = _campus_draws(rng, p)
    half = np.asarray(d["size"]) / 2
    walks = [_draw_walk(rng, half, d, p) for _ in range(_PILOT_WALKS)]
    person_s = np.mean([len(w.lateral) * w.dwell for w in walks])
    warmup = min(max(w.dwell for w in walks), _MAX_WARMUP_S)
    horizon = warmup + (p.frames - 1) * p.dt
    times = np.arange(p.frames) * p.dt
    tracks, groups = [], []
    while not tracks:  # a scene needs someone in it; at the smallest counts an empty draw is merely unlikely
        count = int(rng.poisson(d["objects"] / person_s * horizon))
        walks += [_draw_walk(rng, half, d, p) for _ in range(count - len(walks))]
        t_enter = np.sort(rng.uniform(0.0, horizon, count)) - warmup
        for walk, t0 in zip(walks[:count], t_enter):
            if t0 + walk.dwell + max(0.0, -walk.along.min()) / walk.speed < 0.0:  # all left before the scene
                continue
            members = [tr for tr in _walk_tracks(rng, walk, times - t0, half) if tr[1].any()]
            if len(members) > 1:
                groups.append(tuple(range(len(tracks), len(tracks) + len(members))))
            tracks += members
    return Trajectories(
        positions=np.stack([t[0] for t in tracks], axis=1), present=np.stack([t[1] for t in tracks], axis=1),
        dt=p.dt, ids=tuple(f"ped_{n}" for n in range(len(tracks))),
        meta={"size": d["size"], "drawn": d, "groups": tuple(groups)},
    )


# ---------------------------------------------------------------------------------------------------- data set

def procedural_dataset(dataset: Dataset, count: int, seed: int,
                       params: ProceduralParams | dict | None = None) -> Dataset:
    """``dataset`` with ``count`` procedural scenes of its kind appended to its scenes and its train split.

    Validation and test scenes keep their indices (the new scenes come after every existing one), as with
    ``rllabel.data.augment.add_extra_train``; ``count = 0`` returns the data set unchanged.
    """
    extra = procedural_scenes(dataset.kind, count, seed, params)
    if not extra:
        return dataset
    first = len(dataset.scenes)
    train = list(dataset.splits["train"]) + list(range(first, first + len(extra)))
    return replace(dataset, scenes=list(dataset.scenes) + extra, splits={**dataset.splits, "train": train})


def _print_stats(count: int = 64, seed: int = 0) -> None:
    """The docstring's table rows: Table 1 statistics of ``count`` default scenes per kind."""
    for kind in KINDS:
        st = scene_stats(procedural_scenes(kind, count, seed))
        print(f"procedural {kind}: scenes {st['scenes']}, avg max #objects {st['avg_max_objects']:.2f}, "
              f"avg speed {st['avg_speed']:.2f} m/s, avg moving distance {st['avg_distance']:.2f} m")


if __name__ == "__main__":
    _print_stats()
