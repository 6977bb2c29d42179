"""Time the look-ahead planners for one scene, as an AR app would run them (README, the planner paragraph).

    python eval/planner_latency.py [--decisions 30] [--methods lookahead,lookahead-wide,lookahead-lean,lookahead-rl]
                                   [--out FILE.json]

For the first test scene of each data set: each planner's wall time per 0.1 s decision (median over
``decisions`` consecutive decisions, the planner driving). ``lookahead-rl`` plans over the data set's shipped
policy (``policies/<ds>.pt``). A decision fits in real time when it takes under 100 ms.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

import rllabel.baselines  # noqa: F401  (registers the force baseline the planners over it correct)
from rllabel.data import load_dataset
from rllabel.envs import config_for, split_indices
from rllabel.envs.factory import make_world
from rllabel.envs.rollout import rollout
from rllabel.experiments.lookahead import LOOKAHEAD_METHODS, LookaheadTeacher, lookahead_config
from rllabel.experiments.policy_lookahead import POLICY_LOOKAHEAD_METHODS, PolicyLookahead
from rllabel.resources import shipped_policy


class _TimedPlanner:
    """A planner as a method that times each of its decisions."""

    output, square_half = "action", None

    def __init__(self, plan, per_env: int | None = None):
        self.plan, self.per_env, self.times, self.labels, self.num_slots = plan, per_env, [], [], None

    def reset(self, num_envs: int, num_slots: int) -> None:
        self.num_slots = num_slots

    def __call__(self, obs, view):
        self.labels.append(int(obs.agent_mask.sum()))
        t0 = time.perf_counter()
        actions, _ = self.plan()
        self.times.append(time.perf_counter() - t0)
        return actions


def timed_planner(name: str, dataset, scene: int, decisions: int) -> _TimedPlanner:
    """Drive one scene of ``dataset`` with planner ``name`` for ``decisions`` decisions, timing each."""
    if name in POLICY_LOOKAHEAD_METHODS:
        base = config_for(dataset)
        planner = PolicyLookahead(shipped_policy(dataset.name), base, dataset.name, lookahead_config("lookahead-lean"),
                                  name=name, **POLICY_LOOKAHEAD_METHODS[name])
        world = make_world([dataset.scenes[scene]], dataset.kind, replace(base, **planner.env_overrides))
        world.reset(scene_ids=np.arange(1))
        planner.bind(world)
        timed = _TimedPlanner(planner.plan, planner.per_env)
    elif name in LOOKAHEAD_METHODS:
        world = make_world([dataset.scenes[scene]], dataset.kind, config_for(dataset, residual_force=dataset.name))
        world.reset(scene_ids=np.arange(1))
        teacher = LookaheadTeacher(world, lookahead_config(name))
        timed = _TimedPlanner(teacher.plan, teacher.per_env)
    else:
        raise SystemExit(f"unknown planner {name!r}; expected one of "
                         f"{', '.join([*LOOKAHEAD_METHODS, *POLICY_LOOKAHEAD_METHODS])}")
    rollout(world, timed, max_steps=decisions)
    return timed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--decisions", type=int, default=30)
    ap.add_argument("--methods", default="lookahead,lookahead-wide")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = []
    for name in ("nba", "stu"):
        ds = load_dataset(name)
        scene = split_indices(ds, "test")[0]
        for method in [m.strip() for m in args.methods.split(",") if m.strip()]:
            timed = timed_planner(method, ds, scene, args.decisions)
            times, labels = timed.times, timed.labels
            row = {"dataset": name, "scene": scene, "method": method, "label_slots": timed.num_slots,
                   "labels_mean": float(np.mean(labels)), "branches": timed.per_env,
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
