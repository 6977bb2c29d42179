"""Scene statistics in the paper's Table 1 layout.

Table 1 of RL-Label characterises each data set by three numbers. Their exact definitions are not in the paper; the
ones below reproduce the NBA row to the digit on the authors' own scene file (``nba_full_split.csv``: 10, 1.879 m/s,
28.187 m), so they are taken as the paper's, and the STU scenes are tuned against them.
"""

from __future__ import annotations

from typing import Iterable, Mapping

import numpy as np

from rllabel.data.trajectories import Trajectories

PAPER_TABLE1 = {
    "nba": {"scenes": 26, "avg_max_objects": 10, "avg_speed": 1.88, "avg_distance": 28.19},
    "stu": {"scenes": 26, "avg_max_objects": 20, "avg_speed": 1.29, "avg_distance": 9.82},
}
"""The paper's Table 1 (26 scenes of 15 s per data set)."""


def scene_stats(scenes: Iterable[Trajectories]) -> dict:
    """Table 1 statistics of a list of scenes.

    Definitions (the ones that reproduce the paper's NBA row exactly):

    * ``avg_max_objects``: per scene, the largest number of objects present in one frame; mean over scenes.
    * ``avg_speed``: ``|p[t+1] - p[t]| / dt`` for every pair of consecutive frames in which the same object is
      present in both, pooled over all objects and scenes (so objects seen longer weigh more).
    * ``avg_distance``: per (object, scene) pair, the object's path length within the scene (sum of those steps);
      mean over all pairs in which the object is present at least once.

    Returns:
        ``{"scenes": int, "avg_max_objects": float, "avg_speed": float, "avg_distance": float}``; the averages are
        NaN for an empty list.
    """
    max_objects: list[int] = []
    step_sum = 0.0
    step_count = 0
    paths: list[np.ndarray] = []
    for scene in scenes:
        pres = scene.present
        max_objects.append(int(pres.sum(axis=1).max()))
        both = pres[1:] & pres[:-1]
        # np.where, not a product: positions of absent objects are undefined and may even be non-finite.
        with np.errstate(invalid="ignore", over="ignore"):
            steps = np.where(both, np.linalg.norm(np.diff(scene.positions, axis=0), axis=-1), 0.0)
        step_sum += float(steps.sum()) / scene.dt
        step_count += int(both.sum())
        paths.append(steps.sum(axis=0)[pres.any(axis=0)])
    nan = float("nan")
    all_paths = np.concatenate(paths) if paths else np.zeros(0)
    return {
        "scenes": len(max_objects),
        "avg_max_objects": float(np.mean(max_objects)) if max_objects else nan,
        "avg_speed": step_sum / step_count if step_count else nan,
        "avg_distance": float(all_paths.mean()) if len(all_paths) else nan,
    }


def format_table1(stats: Mapping, name: str) -> str:
    """Markdown table of ``stats`` (from :func:`scene_stats`) beside the paper's Table 1 row for ``name``.

    ``name`` is matched case-insensitively to ``nba`` or ``stu``; for any other data set the paper's columns read
    "n/a" so that the table still shows what is being compared with what.
    """
    paper = PAPER_TABLE1.get(name.strip().lower())
    head = ("| data set | scenes | avg max #objects | avg speed (m/s) | avg moving distance per scene (m) |\n"
            "|---|---|---|---|---|\n")
    if paper is None:
        row_paper = f"| {name} (paper) | n/a | n/a | n/a | n/a |\n"
    else:
        row_paper = (f"| {name} (paper) | {paper['scenes']} | {paper['avg_max_objects']} | "
                     f"{paper['avg_speed']:.2f} | {paper['avg_distance']:.2f} |\n")
    ours = (f"| {name} (rllabel) | {stats['scenes']} | {stats['avg_max_objects']:.2f} | "
            f"{stats['avg_speed']:.2f} | {stats['avg_distance']:.2f} |\n")
    return head + row_paper + ours
