"""Per-frame cost of LabelPlacer against the number of objects, all-pairs neighbour search against the k-d tree.

    MUJOCO_GL=egl .venv/bin/python eval/placer_scaling.py [--objects 100,500,2000]

Random objects on a court scaled to keep their density; a policy that returns zeros, so the time is the
neighbour search, observation and dynamics of a frame with a decision (median of 5 frames). Both columns are
measured in one run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import rllabel.envs.observations as observations
from rllabel.envs.config import env_config
from rllabel.runtime import LabelPlacer


def frame_ms(n: int, kd_min_labels: int, frames: int = 5) -> float:
    observations.KD_TREE_MIN_LABELS = kd_min_labels
    rng = np.random.default_rng(0)
    side = 28 * max(1.0, (n / 10) ** 0.5)
    pos, vel = rng.uniform(-side / 2, side / 2, (n, 2)), rng.normal(0, 1, (n, 2))
    placer = LabelPlacer(lambda own, neigh, mask: np.zeros((own.shape[0], 2)), config=env_config("nba"))
    placer.update(list(range(n)), pos, vel, dt=0.1)
    times = []
    for i in range(frames):
        t0 = time.perf_counter()
        placer.update(list(range(n)), pos + vel * 0.1 * (i + 1), vel, dt=0.1)  # 0.1 s: every frame decides
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", default="100,500,2000")
    args = ap.parse_args(argv)
    default = observations.KD_TREE_MIN_LABELS
    print("| objects | all pairs (ms) | k-d tree (ms) |\n|---|---|---|")
    for n in (int(x) for x in args.objects.split(",")):
        print(f"| {n} | {frame_ms(n, 10 ** 9):.1f} | {frame_ms(n, default):.1f} |")
    observations.KD_TREE_MIN_LABELS = default
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
