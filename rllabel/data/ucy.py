"""Loaders for the UCY "Crowds by Example" pedestrian data (Lerner, Chrysanthou, Lischinski 2007).

Credit Lerner et al. 2007 whenever this data is used. Three formats are read (``ucy/PROVENANCE.md`` documents each):

* the original spline annotations (``.vsp``), which every other version is derived from;
* the ETH/UCY benchmark text files (metres, 2.5 Hz);
* the RL-Label authors' processed ``student_all.csv`` (metres in the authors' frame, 25 Hz).

Scale matters for reproducing the paper: the RL-Label authors scaled the centred pixels by
:data:`RL_LABEL_PIXEL_SCALE` (27 m / 720 px, 14.4 m / 576 px), which is **not metric** but is what the paper's STU
statistics (Table 1: 1.29 m/s, 9.82 m per scene) were measured in. The metric homography of the ETH/UCY benchmark
(OpenTraj ``students03/H.txt``) scales by :data:`UCY_HOMOGRAPHY_SCALE`; with it students walk about 40 % slower
(0.6-0.7 m/s on average). Positions here are always centred on the image centre, so the scene sits around (0, 0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rllabel.data._textio import parse_rows, read_text, row_line
from rllabel.data.trajectories import Trajectories
from rllabel.errors import DataError

VIDEO_FPS = 25.0
"""Frame rate of the UCY videos; the ``frame`` numbers in every UCY file count these frames."""

RL_LABEL_PIXEL_SCALE = (0.0375, 0.025)
"""Metres per centred pixel (x, y) used by the RL-Label authors for STU. Not metric: it maps the 720 x 576 frame to a
27 x 14.4 m area. Use it to reproduce the paper's scenes and Table 1."""

UCY_HOMOGRAPHY_SCALE = (0.02104651, 0.02386598)
"""Metres per centred pixel (x, y) of the ETH/UCY homography (OpenTraj ``students03/H.txt``, Social-GAN GitHub thread #5):
the metric alternative. The homography also adds an offset (7.58, 6.87) m, which is left out here so that scenes
stay centred like the RL-Label ones."""


def _vsp_count(path: Path, line: str, line_no: int, what: str) -> int:
    head = line.split(" - ", 1)[0].strip()
    try:
        value = int(float(head))
    except (ValueError, OverflowError):  # not a number, or an infinite one ('1e400')
        raise DataError(f"{path}: line {line_no}: expected the {what}, got {line.strip()[:60]!r}") from None
    if value < 0 or value != float(head):
        raise DataError(f"{path}: line {line_no}: invalid {what} {head!r}")
    return value


def load_vsp(path: str | Path, scale: tuple[float, float] = RL_LABEL_PIXEL_SCALE) -> Trajectories:
    """Load a UCY spline file (``.vsp``) as 25 Hz trajectories.

    Each spline is one pedestrian, given by sparse control points (every ~1 s). Positions at every video frame
    between a pedestrian's first and last control point are linearly interpolated, as OpenTraj and most papers do
    (it reproduces the ETH/UCY metre files to a few centimetres); outside that span the pedestrian is absent.
    Parsing stops after the announced number of splines, or at the obstacle section that ``students003.vsp``
    appends (line and cylinder obstacles are scene geometry, not trajectories).

    Args:
        path: The ``.vsp`` file (ASCII, CRLF or LF line endings).
        scale: Metres per centred pixel (x, y). The default is the RL-Label authors' scale, which is not metric;
            pass :data:`UCY_HOMOGRAPHY_SCALE` for metric positions.

    Returns:
        Trajectories with ``dt`` = 0.04 s, frame 0 = video frame 0, ids = the 1-based spline index (the pedestrian
        id of the ETH/UCY text files), and ``meta`` holding ``file``, ``scale`` and ``frame_rate``.

    Raises:
        DataError: Missing file, bad counts, a control point that is not ``x y frame gaze``, non-numeric or
            non-finite values, frames that do not increase within a spline, a file cut short, or no splines.
    """
    path = Path(path)
    lines = read_text(path).splitlines()
    if not any(line.strip() for line in lines):
        raise DataError(f"{path}: the file is empty")
    num_splines = _vsp_count(path, lines[0], 1, "number of splines")
    splines: list[np.ndarray] = []
    i = 1
    while len(splines) < num_splines:
        while i < len(lines) and not lines[i].strip():
            i += 1
        if i >= len(lines) or "obstacle" in lines[i]:
            raise DataError(f"{path}: truncated file, {num_splines} splines announced but only {len(splines)} found")
        k = _vsp_count(path, lines[i], i + 1, "number of control points")
        if k == 0:
            raise DataError(f"{path}: line {i + 1}: spline {len(splines) + 1} has no control points")
        body = [line.split(" - ", 1)[0] for line in lines[i + 1 : i + 1 + k]]
        if len(body) < k:
            raise DataError(f"{path}: truncated file, spline {len(splines) + 1} announces {k} control points "
                            f"but the file ends after {len(body)}")
        pts = parse_rows(path, body, ("x", "y", "frame", "gaze"), delimiter=None, first_line_no=i + 2)
        if len(pts) != k:
            raise DataError(f"{path}: line {i + 1}: spline {len(splines) + 1} has a blank line among its "
                            "control points")
        if (np.diff(pts[:, 2]) <= 0).any():
            raise DataError(f"{path}: spline {len(splines) + 1} (line {i + 1}): frame numbers do not increase")
        if (pts[:, 2] < 0).any() or not np.allclose(pts[:, 2], np.round(pts[:, 2])):
            raise DataError(f"{path}: spline {len(splines) + 1} (line {i + 1}): frame numbers must be whole and >= 0")
        splines.append(pts)
        i += 1 + k
    if not splines:
        raise DataError(f"{path}: the file announces no splines, so it holds no trajectories")
    num_frames = int(max(p[-1, 2] for p in splines)) + 1
    positions = np.zeros((num_frames, len(splines), 2))
    present = np.zeros((num_frames, len(splines)), dtype=bool)
    sx, sy = scale
    for n, pts in enumerate(splines):
        f0, f1 = int(pts[0, 2]), int(pts[-1, 2])
        frames = np.arange(f0, f1 + 1, dtype=np.float64)
        positions[f0 : f1 + 1, n, 0] = np.interp(frames, pts[:, 2], pts[:, 0]) * sx
        positions[f0 : f1 + 1, n, 1] = np.interp(frames, pts[:, 2], pts[:, 1]) * sy
        present[f0 : f1 + 1, n] = True
    return Trajectories(
        positions=positions,
        present=present,
        dt=1.0 / VIDEO_FPS,
        ids=tuple(str(n + 1) for n in range(len(splines))),
        source=str(path),
        meta={"file": str(path), "scale": tuple(scale), "frame_rate": VIDEO_FPS, "format": "vsp"},
    )


def load_ethucy_txt(path: str | Path) -> Trajectories:
    """Load an ETH/UCY benchmark text file: ``frame  ped_id  x  y`` in metres, tab or space separated.

    The frames are 25 fps video frame numbers sampled every 10 frames, so the result has ``dt`` = 0.4 s (the step is
    read from the file: the smallest gap between distinct frames). A pedestrian is present exactly at the frames
    where it has a row; nothing is interpolated here (``scenes.resample`` does that when 25 Hz scenes are made).

    Raises:
        DataError: Missing or empty file, rows that are not 4 numbers, non-finite values, a negative frame number,
            frames that are not on a regular grid, or a pedestrian with two rows for the same frame.
    """
    path = Path(path)
    lines = read_text(path).splitlines()
    table = parse_rows(path, lines, ("frame", "ped_id", "x", "y"), delimiter=None)
    negative = np.flatnonzero(table[:, 0] < 0)
    if len(negative):  # a video frame number is never negative: the row would start a phantom recording
        r = int(negative[0])
        raise DataError(f"{path}: line {row_line(lines, r)}: negative frame number {table[r, 0]:g} (video frames "
                        "count from 0)")
    frames = np.unique(table[:, 0])
    step = float(np.diff(frames).min()) if len(frames) > 1 else 10.0
    index = (table[:, 0] - frames[0]) / step
    if not np.allclose(index, np.round(index), atol=1e-6):
        raise DataError(f"{path}: frame numbers are not on a regular grid of {step:g} frames")
    t = np.round(index).astype(np.int64)
    peds, n = np.unique(table[:, 1], return_inverse=True)
    if len(np.unique(t * len(peds) + n)) != len(t):
        raise DataError(f"{path}: a pedestrian has two rows for the same frame")
    positions = np.zeros((int(t.max()) + 1, len(peds), 2))
    present = np.zeros(positions.shape[:2], dtype=bool)
    positions[t, n] = table[:, 2:4]
    present[t, n] = True
    ids = tuple(str(int(p)) if float(p).is_integer() else str(p) for p in peds)
    return Trajectories(
        positions=positions, present=present, dt=step / VIDEO_FPS, ids=ids, source=str(path),
        meta={"file": str(path), "first_frame": float(frames[0]), "frame_step": step, "format": "ethucy"},
    )


def load_rl_label_students_csv(path: str | Path) -> Trajectories:
    """Load the RL-Label authors' ``student_all.csv``: ``start_time_s, person_idx, x_m, y_m``, no header.

    Each person's rows are one block of consecutive 0.04 s samples starting at ``start_time_s`` (the same value on
    every row of the block). Positions are in the authors' (non-metric, :data:`RL_LABEL_PIXEL_SCALE`) frame.

    Raises:
        DataError: Missing or empty file, rows that are not 4 numbers, non-finite values, a negative start time, a
            start time that changes within a person's block, or a person whose rows are split into two blocks.
    """
    path = Path(path)
    table = parse_rows(path, read_text(path).splitlines(), ("start_time_s", "person_idx", "x_m", "y_m"))
    dt = 1.0 / VIDEO_FPS
    cut = np.flatnonzero(np.diff(table[:, 1]) != 0) + 1
    starts = np.concatenate([[0], cut])
    stops = np.concatenate([cut, [len(table)]])
    persons = table[starts, 1]
    uniq, counts = np.unique(persons, return_counts=True)
    if (counts > 1).any():
        raise DataError(f"{path}: the rows of person_idx {uniq[counts > 1][0]:g} are not contiguous "
                        "(they appear in two separate blocks)")
    first_frames = []
    for a, b in zip(starts, stops):
        if np.ptp(table[a:b, 0]) > 1e-9:
            raise DataError(f"{path}: line {a + 1}: start_time_s changes within the rows of person {table[a, 1]:g}")
        if table[a, 0] < 0:
            raise DataError(f"{path}: line {a + 1}: negative start time {table[a, 0]:g}")
        first_frames.append(int(round(table[a, 0] / dt)))
    num_frames = max(f + (b - a) for f, a, b in zip(first_frames, starts, stops))
    positions = np.zeros((num_frames, len(persons), 2))
    present = np.zeros((num_frames, len(persons)), dtype=bool)
    for n, (f, a, b) in enumerate(zip(first_frames, starts, stops)):
        positions[f : f + b - a, n] = table[a:b, 2:4]
        present[f : f + b - a, n] = True
    ids = tuple(str(int(p)) if float(p).is_integer() else str(p) for p in persons)
    return Trajectories(positions=positions, present=present, dt=dt, ids=ids, source=str(path),
                        meta={"file": str(path), "format": "rl_label_students"})
