"""The one trajectory type every part of rllabel consumes.

A :class:`Trajectories` holds the ground positions of N objects over T frames at a fixed time step.
Objects that are not present in a frame (off court, not yet entered, already left) have
``present[t, n] == False``; their positions there are meaningless and set to 0.  Loaders for every
public format produce this type, scene making cuts it into windows, and the environment reads it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from rllabel.errors import DataError


@dataclass(frozen=True)
class Trajectories:
    """Positions of N objects over T frames, metres on the ground plane (MuJoCo x, y)."""

    positions: np.ndarray
    """[T, N, 2] float64 metres; undefined (0) where not present."""
    present: np.ndarray
    """[T, N] bool: the object is in the scene at this frame."""
    dt: float
    """Seconds between frames (0.04 s for the 25 Hz data)."""
    ids: tuple[str, ...]
    """A stable id per object (player name, pedestrian index)."""
    names: tuple[str, ...] | None = None
    """Display names where known (NBA player names)."""
    teams: tuple[str, ...] | None = None
    """Team abbreviations where known (NBA)."""
    source: str = ""
    """Where the data came from (file path and window), for messages and metadata."""
    meta: dict = field(default_factory=dict)
    """Free-form provenance (e.g. start frame of a window)."""

    def __post_init__(self) -> None:
        validate(self)

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def num_objects(self) -> int:
        return int(self.positions.shape[1])

    @property
    def duration(self) -> float:
        """Seconds covered from the first to the last frame."""
        return (self.num_frames - 1) * self.dt

    def window(self, start: int, stop: int, source: str | None = None) -> "Trajectories":
        """Frames ``start:stop`` with objects never present in them dropped."""
        pos = self.positions[start:stop]
        pres = self.present[start:stop]
        keep = pres.any(axis=0)
        pick = lambda seq: None if seq is None else tuple(s for s, k in zip(seq, keep) if k)
        return replace(
            self,
            positions=np.ascontiguousarray(pos[:, keep]),
            present=np.ascontiguousarray(pres[:, keep]),
            ids=pick(self.ids),
            names=pick(self.names),
            teams=pick(self.teams),
            source=source or f"{self.source}[{start}:{stop}]",
            meta={**self.meta, "start_frame": int(self.meta.get("start_frame", 0)) + start},
        )


def map_frame_meta(meta: dict, num_frames: int, fn) -> dict:
    """``meta`` with ``fn`` applied to every per-frame array (``num_frames`` values, e.g. the game clock), so
    operations on the frames (a window, playing backwards) keep such arrays aligned with the positions."""
    return {k: (fn(v) if isinstance(v, np.ndarray) and v.ndim >= 1 and len(v) == num_frames else v)
            for k, v in meta.items()}


MAX_EXTENT_M = 100.0
"""Largest plausible |x| or |y| of an object (m). The real scenes stay within 16 m of their centre."""
MAX_SPEED_M_S = 20.0
"""Largest plausible object speed between consecutive frames (m/s). The real data's fastest is 11.8 m/s (a
SportVU player at a clock correction); a sprinter reaches about 12."""


COURT_HALF_EXTENT_M = (17.0, 10.5)
"""Largest plausible |x|, |y| (m) on a basketball court (28 x 15 m; SportVU reaches a few feet out of bounds,
at most 15.6 and 8.9 m in the real data): a swapped x / y column lands outside."""


def _line(traj: Trajectories, frame: int, obj: int) -> str:
    """", line L" when the scene knows the file line of each object's first row (one row per frame)."""
    first = traj.meta.get("first_line") if isinstance(traj.meta, dict) else None
    if first is None or len(first) != traj.positions.shape[1] or traj.meta.get("start_frame", 0):
        return ""
    return f", line {first[obj] + frame}"


def check_motion(traj: Trajectories, kind: str | None = None) -> Trajectories:
    """Raise :class:`DataError` if an object of a scene jumps faster than :data:`MAX_SPEED_M_S` between frames,
    or (``kind='court'``) stands off the court by more than :data:`COURT_HALF_EXTENT_M` allows.

    Applied to the scenes a data set is made of, not to whole recordings: a raw SportVU quarter jumps at dead
    balls and clock corrections, and the scene cutter leaves those out; inside a scene a jump is bad data.
    """
    pos, pres = traj.positions, traj.present
    if kind == "court":
        off = (np.abs(pos) > np.array(COURT_HALF_EXTENT_M)).any(-1) & pres
        if off.any():
            f, j = np.argwhere(off)[0]
            where = f" in {traj.source}" if traj.source else ""
            raise DataError(f"position ({pos[f, j, 0]:.3g}, {pos[f, j, 1]:.3g}) m is off the court{where}{_line(traj, f, j)} at frame {f}, "
                            f"object {traj.ids[j]}: court positions lie within +-{COURT_HALF_EXTENT_M[0]:g} x "
                            f"+-{COURT_HALF_EXTENT_M[1]:g} m of its centre")
    both = pres[1:] & pres[:-1]
    step = np.linalg.norm(np.diff(pos, axis=0), axis=-1) / traj.dt
    fast = both & (step > MAX_SPEED_M_S)
    if fast.any():
        f, j = np.argwhere(fast)[0]
        where = f" in {traj.source}" if traj.source else ""
        raise DataError(f"implausible jump of {step[f, j] * traj.dt:.3g} m in {traj.dt:g} s ({step[f, j]:.3g} m/s){where}"
                        f"{_line(traj, f + 1, j)} "
                        f"between frames {f} and {f + 1}, object {traj.ids[j]}: objects move at most "
                        f"{MAX_SPEED_M_S:g} m/s")
    return traj


def validate(traj: Trajectories) -> None:
    """Raise :class:`DataError` with a clear message if ``traj`` is not usable.

    Why here: every loader funnels through the constructor, so NaN/inf coordinates, empty scenes and
    shape mismatches are caught once, with the file name, instead of surfacing as NaN rewards later.
    """
    where = f" in {traj.source}" if traj.source else ""
    pos, pres = traj.positions, traj.present
    if not isinstance(pos, np.ndarray) or pos.ndim != 3 or pos.shape[-1] != 2:
        raise DataError(f"positions must be an array of shape [T, N, 2]{where}, got {getattr(pos, 'shape', type(pos))}")
    if not isinstance(pres, np.ndarray) or pres.shape != pos.shape[:2]:
        raise DataError(f"presence mask must have shape {pos.shape[:2]}{where}, got {getattr(pres, 'shape', type(pres))}")
    if pres.dtype != bool:
        raise DataError(f"presence mask must be boolean{where}")
    if pos.shape[0] < 2:
        raise DataError(f"a scene needs at least 2 frames{where}, got {pos.shape[0]}")
    if pos.shape[1] == 0 or not pres.any():
        raise DataError(f"the scene has no objects{where}")
    if not np.isfinite(pos[pres]).all():
        bad = np.argwhere(~np.isfinite(pos).all(axis=-1) & pres)[0]
        raise DataError(f"non-finite position (NaN or inf){where} at frame {bad[0]}, object {bad[1]}")
    if not (np.isfinite(traj.dt) and traj.dt > 0):
        raise DataError(f"time step must be positive{where}, got {traj.dt}")
    name = lambda j: traj.ids[j] if len(traj.ids) == pos.shape[1] else j
    far = (np.abs(pos) > MAX_EXTENT_M).any(-1) & pres
    if far.any():
        f, j = np.argwhere(far)[0]
        raise DataError(f"implausible position ({pos[f, j, 0]:.4g}, {pos[f, j, 1]:.4g}) m{where}{_line(traj, f, j)} at frame {f}, "
                        f"object {name(j)}: positions must lie within {MAX_EXTENT_M:g} m of the scene's centre")

    if len(traj.ids) != pos.shape[1]:
        raise DataError(f"{len(traj.ids)} ids for {pos.shape[1]} objects{where}")
    for label, seq in (("names", traj.names), ("teams", traj.teams)):
        if seq is not None and len(seq) != pos.shape[1]:
            raise DataError(f"{len(seq)} {label} for {pos.shape[1]} objects{where}")
