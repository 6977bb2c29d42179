"""Benchmarks: how fast the environment (and later the policies and training) run on this machine.

Numbers from here go into the README with the command that produced them; tests never assert timings.
"""

from __future__ import annotations

import json
import os
import platform
import time

import numpy as np
import torch


def bench_env(dataset, num_envs: int = 256, decisions: int = 100, warmup: int = 5, seed: int = 0,
              threads: int | None = None) -> dict:
    """Label-decisions per second of the TorchRL environment under uniform random actions.

    Every reward term and observation is computed, as in training. A label-decision is one present
    label's decision (its 5 physics steps, rays, crossings, observation), so the figure is comparable
    across data sets with different object counts.
    """
    from rllabel.envs import make_env

    if threads:
        torch.set_num_threads(threads)
    env = make_env(dataset, "all", num_envs=num_envs, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    td = env.reset()
    shape = env.action_spec["agents", "action"].shape

    def run(n):
        nonlocal td
        labels = 0
        for _ in range(n):
            labels += int(env.world.obs.present.sum())
            td.set(("agents", "action"), torch.rand(shape, generator=gen) * 2 - 1)
            _, td = env.step_and_maybe_reset(td)
        return labels

    run(warmup)
    t0 = time.perf_counter()
    labels = run(decisions)
    wall = time.perf_counter() - t0
    return {
        "benchmark": "env",
        "dataset": dataset.name,
        "num_envs": num_envs,
        "decisions": decisions,
        "num_slots": env.num_slots,
        "wall_s": wall,
        "env_decisions_per_s": decisions * num_envs / wall,
        "physics_steps_per_s": decisions * num_envs * env.config.physics_steps_per_decision / wall,
        "label_decisions_per_s": labels / wall,
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
    }


def write_json(result: dict, path: str | None) -> None:
    if path:
        with open(path, "w") as f:
            json.dump(result, f, indent=2)


def format_env(result: dict) -> str:
    return "\n".join([
        f"dataset: {result['dataset']}  envs: {result['num_envs']}  slots: {result['num_slots']}  decisions: {result['decisions']}",
        f"wall_s: {result['wall_s']:.2f}",
        f"env_decisions_per_s: {result['env_decisions_per_s']:.0f}",
        f"physics_steps_per_s: {result['physics_steps_per_s']:.0f}",
        f"label_decisions_per_s: {result['label_decisions_per_s']:.0f}",
    ])
