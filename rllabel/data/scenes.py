"""Cutting long recordings into the 15 s scenes that training and evaluation run on.

Every scene of every data set has :data:`SCENE_FRAMES` = 376 rows at 25 Hz, the length of the paper's NBA scenes
(``nba_full_split.csv``): 375 intervals of 0.04 s = 15.0 s, i.e. exactly 150 decisions of 0.1 s. Scenes never
overlap in time, so no object's trajectory appears in two scenes (the paper's rule, which also keeps the test
scenes free of training data).

NBA (court) scenes
    A window is usable only if, on every step inside it, (1) the game clock runs: it decreases by 0.04 s within
    :data:`CLOCK_STEP_TOLERANCE_S` (the per-player CSVs only contain running-clock moments, so a stoppage shows up
    as a jump; raw logs show it as a clock that stands still); (2) no player moves faster than
    :data:`MAX_SPEED_M_S` (such steps are tracking glitches or the seams of a stoppage: "teleports"); (3) the set of
    players on the court does not change (substitutions). Windows are then chosen greedily from the start of the
    recording, each as early as possible, which yields the largest possible number of non-overlapping windows.
    The paper's 26 scenes (``nba_full_split.csv``) were hand-picked by the authors and are loaded as they are.

STU (campus) scenes: how the paper's lost STU file is rebuilt
    Sources: the UCY students splines, scaled with the RL-Label pixel scale (0.0375, 0.025) m/px (the scale the
    paper's Table 1 was measured in), linearly interpolated at 25 Hz. Scenes are numbered in chronological order:
    ``students003`` first (frames 0-5404: scenes 0-13), then ``students001`` (frames 0-4433: scenes 14-24), each
    tiled from frame 0 with back-to-back 376-frame windows. That gives only 14 + 11 = 25 non-overlapping windows
    (the leftovers, 141 and 298 frames, are too short), so scene 25 is the busiest 376-frame window (most
    pedestrians present at once; start searched in steps of :data:`STU_EXTRA_SEARCH_STEP` frames) of
    ``uni_examples``, the third recording of the UCY university-students scene (OpenTraj's UCY README groups it
    with students01/03), at the same pixel scale: frames 4325-4700, 14 pedestrians, 9 at once. Caveat, measured:
    its view is closer, so its pedestrians cover about twice as many pixels per second
    (median 70 px/s against 31-35 px/s; 2.24 m/s at this scale) and a complete crossing takes ~9 s. The alternative,
    a 12th window of students001 overlapping a neighbour by 78 frames, was rejected because it breaks the no-overlap
    rule.

    Track filter (per pedestrian, over the whole recording, so an identity is kept or dropped in every scene
    alike). The UCY students stand and chat a lot; unfiltered, the 25 students windows average 47 people at once,
    1.00 m/s and 8.7 m per scene. A students pedestrian is dropped when

    * *short*: visible for less than :data:`STU_MIN_TRACK_SECONDS` in the recording (passers-by clipping a corner of
      the view and annotation fragments);
    * *stationary*: visible for more than :data:`STU_MAX_TRACK_SECONDS` (crossing the 27 m wide view at 1.3 m/s
      takes about 21 s; the pedestrians who stay longer average 0.6-0.7 m/s and stand still a third of the time),
      or slower than :data:`STU_MIN_TRACK_SPEED` on average.

    In ``uni_examples`` only the mean-speed test applies (:data:`STU_EXTRA_MIN_SECONDS`,
    :data:`STU_EXTRA_MAX_SECONDS`): nobody there lingers, and the 13.5 s short-track threshold, calibrated on the
    students' wider view, would drop complete crossings and leave 3 people in its busiest window.

    The thresholds were tuned by measuring a grid (12-15 s, 20-30 s, 0-0.5 m/s). Measured on the 26 scenes with
    these defaults (``scene_stats``), against the paper's Table 1: avg max #objects 19.92 (paper 20, -0.4 %), avg
    speed 1.235 m/s (1.29, -4.3 %), avg moving distance 10.60 m (9.82, +8.0 %). No setting of these three filters
    brings the distance much closer without pushing another figure out of the 10 % band. For the record, the three
    scenes of the authors' final file that survive (``train_tasks.csv``) measure 1.31 m/s and 10.4 m. Pedestrians
    enter and leave within a scene (``present`` is False before they enter and after they leave).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from rllabel.data.trajectories import Trajectories, map_frame_meta
from rllabel.errors import DataError

SCENE_FRAMES = 376
"""Rows per scene: 15.0 s at 25 Hz plus the first frame, as in the paper's NBA file."""
SCENE_DT = 0.04
"""Seconds between scene rows (25 Hz)."""

MAX_SPEED_M_S = 12.0
"""Faster steps are teleports (tracking glitches, stoppage seams); no NBA player sprints above ~10 m/s."""
CLOCK_STEP_S = 0.04
"""Game-clock decrease per 25 Hz moment while the clock runs."""
CLOCK_STEP_TOLERANCE_S = 0.015
"""Allowed deviation from :data:`CLOCK_STEP_S`: the logged clock is rounded to 0.01 s, so steps of 0.03 and 0.05 s
are normal (1,374 of 18,139 steps in CLE @ GSW Q1); 0 (stopped) or jumps are not."""

STU_MIN_TRACK_SECONDS = 13.5
"""STU: drop pedestrians visible for less than this (short tracks)."""
STU_MAX_TRACK_SECONDS = 26.0
"""STU: drop pedestrians visible for longer than this (they mostly stand or linger)."""
STU_MIN_TRACK_SPEED = 0.3
"""STU: drop pedestrians whose mean speed over their track is below this, in m/s at the RL-Label scale (stationary)."""
STU_RECORDINGS = ("students003", "students001")
"""STU scene sources, in scene-number order."""
STU_EXTRA_RECORDING = "uni_examples"
"""Where the 26th STU scene comes from."""
STU_EXTRA_SEARCH_STEP = 25
"""Start-frame step (1 s) of the search for the busiest window of :data:`STU_EXTRA_RECORDING`."""
STU_EXTRA_MIN_SECONDS = 0.0
"""Short-track threshold for :data:`STU_EXTRA_RECORDING`: none, because its view is closer and a complete crossing
takes only ~9 s (median); the students' 13.5 s would leave 3 people in its busiest window."""
STU_EXTRA_MAX_SECONDS = float("inf")
"""Lingering threshold for :data:`STU_EXTRA_RECORDING`: none (nobody there stays 25 s or stands still)."""
STU_NUM_SCENES = 26


def slice_frames(traj: Trajectories, start: int, stop: int, source: str | None = None) -> Trajectories:
    """``traj.window(start, stop)``, also slicing per-frame ``meta`` arrays (game clock etc.) to the window.

    Why: ``Trajectories.window`` copies ``meta`` as it is, so a scene would otherwise carry the game clock of the
    whole recording instead of its own.
    """
    out = traj.window(start, stop, source=source)
    return replace(out, meta=map_frame_meta(out.meta, traj.num_frames, lambda v: v[start:stop].copy()))


def select_objects(traj: Trajectories, keep: np.ndarray) -> Trajectories:
    """The objects where ``keep`` is True (same frames)."""
    keep = np.asarray(keep, dtype=bool)
    pick = lambda seq: None if seq is None else tuple(s for s, k in zip(seq, keep) if k)
    return replace(traj, positions=np.ascontiguousarray(traj.positions[:, keep]),
                   present=np.ascontiguousarray(traj.present[:, keep]),
                   ids=pick(traj.ids), names=pick(traj.names), teams=pick(traj.teams))


def resample(traj: Trajectories, dt: float = SCENE_DT) -> Trajectories:
    """Linearly interpolate ``traj`` onto a grid of step ``dt`` starting at its first frame.

    An object is present at a new time if the two original frames around it both have it present (or the time
    falls exactly on a frame where it is present); nothing is extrapolated. Per-frame ``meta`` arrays are dropped
    because they cannot be interpolated meaningfully. Used to bring 2.5 Hz ETH/UCY files to the 25 Hz scene rate.
    """
    if abs(traj.dt - dt) < 1e-12:
        return traj
    num = int(np.floor(traj.duration / dt + 1e-9)) + 1
    u = np.arange(num) * dt / traj.dt  # position on the old frame axis
    lo = np.minimum(np.floor(u + 1e-9).astype(np.int64), traj.num_frames - 1)
    hi = np.minimum(lo + 1, traj.num_frames - 1)
    w = np.clip(u - lo, 0.0, 1.0)
    exact = w < 1e-9
    present = traj.present[lo] & (exact[:, None] | traj.present[hi])
    positions = (1 - w)[:, None, None] * traj.positions[lo] + w[:, None, None] * traj.positions[hi]
    positions = np.where(present[..., None], positions, 0.0)
    meta = {k: v for k, v in traj.meta.items()
            if not (isinstance(v, np.ndarray) and v.ndim >= 1 and len(v) == traj.num_frames)}
    return replace(traj, positions=positions, present=present, dt=dt, meta={**meta, "resampled_from_dt": traj.dt})


def step_lengths(traj: Trajectories) -> np.ndarray:
    """``[T-1, N]`` metres moved per step, 0 where the object is not present at both ends."""
    both = traj.present[1:] & traj.present[:-1]
    with np.errstate(invalid="ignore", over="ignore"):
        return np.where(both, np.linalg.norm(np.diff(traj.positions, axis=0), axis=-1), 0.0)


def court_breaks(traj: Trajectories, *, max_speed: float = MAX_SPEED_M_S,
                 clock_tolerance: float = CLOCK_STEP_TOLERANCE_S) -> np.ndarray:
    """``[T-1]`` bool: True where the step from frame t to t+1 must not lie inside a court scene.

    A step breaks a scene on a game stoppage (``meta["game_clock"]`` not decreasing by ~0.04 s; skipped when the
    data has no game clock), a teleport (any present player faster than ``max_speed``) or a line-up change (the
    set of players present changes).
    """
    breaks = (step_lengths(traj) / traj.dt > max_speed).any(axis=1)
    breaks |= (traj.present[1:] != traj.present[:-1]).any(axis=1)
    clock = traj.meta.get("game_clock")
    if isinstance(clock, np.ndarray) and len(clock) == traj.num_frames:
        with np.errstate(invalid="ignore"):
            breaks |= ~(np.abs(-np.diff(clock) - CLOCK_STEP_S * traj.dt / SCENE_DT) <= clock_tolerance)
    return breaks


def greedy_windows(breaks: np.ndarray, length: int = SCENE_FRAMES) -> list[int]:
    """Start frames of non-overlapping windows of ``length`` frames that contain no break step.

    Taking each window as early as possible is optimal for equal-length intervals (the classic interval scheduling
    argument), so this finds the largest number of scenes a recording can give.
    """
    starts, s = [], 0
    bad = np.flatnonzero(breaks)
    while s + length <= len(breaks) + 1:
        inside = bad[(bad >= s) & (bad < s + length - 1)]
        if inside.size:
            s = int(inside[-1]) + 1
        else:
            starts.append(s)
            s += length
    return starts


def court_scenes(traj: Trajectories, length: int = SCENE_FRAMES, **break_kwargs) -> list[Trajectories]:
    """Court scenes (NBA rules: no stoppage, teleport or line-up change) from one long recording."""
    traj = resample(traj) if abs(traj.dt - SCENE_DT) > 1e-12 else traj
    starts = greedy_windows(court_breaks(traj, **break_kwargs), length)
    return [slice_frames(traj, s, s + length, source=f"{traj.source}[{s}:{s + length}]") for s in starts]


def tile_windows(traj: Trajectories, length: int = SCENE_FRAMES) -> list[Trajectories]:
    """Back-to-back windows from frame 0, keeping those in which at least one object is present."""
    traj = resample(traj) if abs(traj.dt - SCENE_DT) > 1e-12 else traj
    out = []
    for s in range(0, traj.num_frames - length + 1, length):
        if traj.present[s : s + length].any():
            out.append(slice_frames(traj, s, s + length, source=f"{traj.source}[{s}:{s + length}]"))
    return out


def track_filter(traj: Trajectories, *, min_seconds: float = STU_MIN_TRACK_SECONDS,
                 max_seconds: float = STU_MAX_TRACK_SECONDS, min_speed: float = STU_MIN_TRACK_SPEED) -> np.ndarray:
    """``[N]`` bool: the objects that are neither short nor stationary over the whole recording.

    Visible time is (frames present - 1) * dt; mean speed is path length / visible time.
    """
    seconds = np.maximum(traj.present.sum(axis=0) - 1, 0) * traj.dt
    speed = step_lengths(traj).sum(axis=0) / np.maximum(seconds, 1e-9)
    return (seconds >= min_seconds) & (seconds <= max_seconds) & (speed >= min_speed)


def stu_scenes(vsp_folder: str | Path, *, min_seconds: float = STU_MIN_TRACK_SECONDS,
               max_seconds: float = STU_MAX_TRACK_SECONDS, min_speed: float = STU_MIN_TRACK_SPEED,
               scale: tuple[float, float] | None = None) -> list[Trajectories]:
    """Rebuild the 26 STU scenes from the UCY spline files in ``vsp_folder`` (see the module docstring).

    Args:
        vsp_folder: Folder with ``students003.vsp``, ``students001.vsp`` and ``uni_examples.vsp``.
        min_seconds, max_seconds, min_speed: The track filter thresholds (defaults tuned to Table 1).
        scale: Metres per centred pixel; default the RL-Label pixel scale.

    Raises:
        DataError: A spline file is missing or malformed.
    """
    from rllabel.data.ucy import RL_LABEL_PIXEL_SCALE, load_vsp

    folder = Path(vsp_folder)
    scale = RL_LABEL_PIXEL_SCALE if scale is None else scale
    filt = dict(min_seconds=min_seconds, max_seconds=max_seconds, min_speed=min_speed)
    scenes: list[Trajectories] = []
    for name in STU_RECORDINGS:
        rec = load_vsp(folder / f"{name}.vsp", scale=scale)
        rec = select_objects(rec, track_filter(rec, **filt))
        scenes.extend(_stu_scene(rec, name, s) for s in range(0, rec.num_frames - SCENE_FRAMES + 1, SCENE_FRAMES))
    rec = _extra_recording(folder, scale, min_speed)
    scenes.append(_stu_scene(rec, STU_EXTRA_RECORDING, busiest_window_start(rec)))
    if len(scenes) != STU_NUM_SCENES:  # pragma: no cover - fixed by the public files
        raise DataError(f"{folder}: expected {STU_NUM_SCENES} STU scenes, made {len(scenes)}")
    return [replace(sc, meta={**sc.meta, "scene": k}) for k, sc in enumerate(scenes)]


def _extra_recording(folder: Path, scale: tuple[float, float], min_speed: float = STU_MIN_TRACK_SPEED) -> Trajectories:
    """:data:`STU_EXTRA_RECORDING` at ``scale``, with its own track filter (the mean-speed test only)."""
    from rllabel.data.ucy import load_vsp

    rec = load_vsp(folder / f"{STU_EXTRA_RECORDING}.vsp", scale=scale)
    return select_objects(rec, track_filter(rec, min_seconds=STU_EXTRA_MIN_SECONDS, max_seconds=STU_EXTRA_MAX_SECONDS,
                                            min_speed=min_speed))


def busiest_window_start(rec: Trajectories) -> int:
    """First frame of the window with the most objects present at once (scene 25's rule; earliest on ties)."""
    counts = rec.present.sum(axis=1)
    starts = range(0, rec.num_frames - SCENE_FRAMES + 1, STU_EXTRA_SEARCH_STEP)
    return max(starts, key=lambda s: (int(counts[s : s + SCENE_FRAMES].max()), -s))


def stu_extra_recording_windows(vsp_folder: str | Path) -> list[Trajectories]:
    """The back-to-back 15 s windows of :data:`STU_EXTRA_RECORDING` that share no frame with STU scene 25.

    Why: scene 25 (a test scene) is the only STU scene from this closer camera, where pedestrians cross the view
    about twice as fast; the students' train scenes never show that. The rest of the recording is unused by any
    split. Windows are tiled from frame 0 up to scene 25's first frame and from its last frame + 1 on, with the
    same track filter and scale as scene 25.
    """
    from rllabel.data.ucy import RL_LABEL_PIXEL_SCALE

    rec = _extra_recording(Path(vsp_folder), RL_LABEL_PIXEL_SCALE)
    test_start = busiest_window_start(rec)
    starts = [*range(0, test_start - SCENE_FRAMES + 1, SCENE_FRAMES),
              *range(test_start + SCENE_FRAMES, rec.num_frames - SCENE_FRAMES + 1, SCENE_FRAMES)]
    out = []
    for s in starts:
        if rec.present[s : s + SCENE_FRAMES].any():
            window = _stu_scene(rec, STU_EXTRA_RECORDING, s)
            window = select_objects(window, window.present.any(0))
            out.append(replace(window, meta={**window.meta, "extra_train": "stu-uni"}))
    return out


def _stu_scene(rec: Trajectories, name: str, start: int) -> Trajectories:
    scene = slice_frames(rec, start, start + SCENE_FRAMES, source=f"{rec.source}[{start}:{start + SCENE_FRAMES}]")
    if not scene.present.any():  # pragma: no cover - every public window has pedestrians
        raise DataError(f"{rec.source}: no pedestrian left in frames {start}-{start + SCENE_FRAMES} after filtering")
    return replace(scene, meta={**scene.meta, "recording": name})
