"""Trajectory data sets: loaders for each public format, 15 s scene making, synthetic scenes, Table 1 statistics.

Entry point: :func:`load_dataset` (``"nba"``, ``"stu"``, ``"synthetic-court"``, ``"synthetic-campus"`` or a path).
The data itself is never shipped with rllabel: :func:`data_root` finds it (``$RLLABEL_DATA`` or
``../shared/data``), and without it the synthetic scenes are used with a notice saying where the public data lives.
"""

from rllabel.data.paths import PUBLIC_DATA_HINT, data_root
from rllabel.data.registry import Dataset, load_dataset
from rllabel.data.scenes import SCENE_FRAMES
from rllabel.data.stats import format_table1, scene_stats
from rllabel.data.trajectories import Trajectories

__all__ = [
    "Dataset",
    "PUBLIC_DATA_HINT",
    "SCENE_FRAMES",
    "Trajectories",
    "data_root",
    "format_table1",
    "load_dataset",
    "scene_stats",
]
