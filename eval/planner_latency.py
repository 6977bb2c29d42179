"""Time the look-ahead planner for one scene, as an AR app would run it (README, the planner paragraph).

    python eval/planner_latency.py [--decisions 30] [--out eval/results/planner-latency/latency.json]

For the first test scene of each data set: the planner's wall time per 0.1 s decision (median over
``decisions`` consecutive decisions, the planner driving), for the default and the wide search. A decision
fits in real time when it takes under 100 ms.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rllabel.data import load_dataset
from rllabel.envs import config_for, split_indices
from rllabel.envs.rollout import rollout
from rllabel.envs.factory import make_world
from rllabel.experiments.lookahead import LookaheadTeacher, lookahead_config


class _TimedPlanner:
    """The planner as a method that times each of its decisions."""

    output, square_half = "action", None

    def __init__(self, teacher):
        self.teacher, self.times, self.labels = teacher, [], []

    def reset(self, num_envs: int, num_slots: int) -> None:
        pass

    def __call__(self, obs, view):
        self.labels.append(int(obs.agent_mask.sum()))
        t0 = time.perf_counter()
        corrections, _ = self.teacher.plan()
        self.times.append(time.perf_counter() - t0)
        return corrections


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--decisions", type=int, default=30)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    rows = []
    for name in ("nba", "stu"):
        ds = load_dataset(name)
        scene = split_indices(ds, "test")[0]
        for method in ("lookahead", "lookahead-wide"):
            world = make_world([ds.scenes[scene]], ds.kind, config_for(ds, residual_force=name))
            world.reset(scene_ids=np.arange(1))
            timed = _TimedPlanner(LookaheadTeacher(world, lookahead_config(method)))
            rollout(world, timed, max_steps=args.decisions)
            teacher, times, labels = timed.teacher, timed.times, timed.labels
            row = {"dataset": name, "scene": scene, "method": method, "label_slots": world.num_slots,
                   "labels_mean": float(np.mean(labels)), "branches": teacher.per_env,
                   "median_ms": 1000 * float(np.median(times)), "max_ms": 1000 * float(np.max(times))}
            rows.append(row)
            print(f"{name} scene {scene} {method}: {row['labels_mean']:.1f} labels ({row['label_slots']} slots), "
                  f"{row['branches']} branches, median {row['median_ms']:.0f} ms, max {row['max_ms']:.0f} ms "
                  f"per 0.1 s decision", flush=True)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
