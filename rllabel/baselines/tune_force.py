"""Random search of the force baseline's weights on the train and validation scenes.

Objective (lower is better): OCC + INT + 0.01 * DIST_m, pooled over the train and validation scenes of a
data set; test scenes are never touched. Many settings run side by side in one batched world (settings x
scenes environments), so a few hundred settings take minutes on two cores.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, fields

import numpy as np

from rllabel.baselines.force import ForceBaseline, ForceWeights
from rllabel.envs import config_for, split_indices
from rllabel.evaluation.quick import run_quick
from rllabel.envs.factory import make_world
from rllabel.geometry.metrics import objective

SPACE = {
    # name: (low, high, log-uniform?)
    "label_repulsion": (0.5, 30.0, True),
    "object_repulsion": (0.3, 30.0, True),
    "margin": (0.0, 0.3, False),
    "anchor": (0.02, 5.0, True),
    "crossing": (0.02, 5.0, True),
    "edge": (0.5, 10.0, True),
    "lookahead": (0.0, 1.0, False),
    "gain": (0.5, 15.0, True),
    "max_speed": (0.5, 4.0, False),
    "smoothing": (0.0, 0.9, False),
    "deadband": (0.0, 0.4, False),
}


def sample(rng: np.random.Generator, n: int) -> list[dict]:
    out = []
    for _ in range(n):
        d = {}
        for k, (lo, hi, log) in SPACE.items():
            d[k] = float(np.exp(rng.uniform(np.log(lo), np.log(hi)))) if log else float(rng.uniform(lo, hi))
        out.append(d)
    return out


def pooled_objective(m: dict) -> float:
    return objective(m["OCC"], m["INT"], m["DIST_m"])


def tune(dataset, num_settings: int = 256, per_batch: int = 32, seed: int = 0, include_default: bool = True,
         log=print) -> dict:
    """Evaluate ``num_settings`` random settings; returns the search record (every setting and score)."""
    cfg = config_for(dataset)
    scene_ids = split_indices(dataset, "train") + split_indices(dataset, "val")
    scenes = [dataset.scenes[i] for i in scene_ids]
    rng = np.random.default_rng(seed)
    settings = ([asdict(ForceWeights())] if include_default else []) + sample(rng, num_settings)
    n_sc = len(scenes)
    results = []
    t0 = time.perf_counter()
    for start in range(0, len(settings), per_batch):
        batch = settings[start:start + per_batch]
        world = make_world(scenes * len(batch), dataset.kind, cfg)
        arrays = {f.name: np.repeat([s[f.name] for s in batch], n_sc) for f in fields(ForceWeights)}
        policy = ForceBaseline(cfg, ForceWeights(**arrays))
        m = run_quick(world, policy, np.arange(world.num_envs))
        for k, s in enumerate(batch):
            sl = slice(k * n_sc, (k + 1) * n_sc)
            frames = m["label_frames"][sl].sum()
            pooled = {
                "OCC": float((m["OCC"][sl] * m["label_frames"][sl]).sum() / frames),
                "INT": float((m["INT"][sl] * m["label_frames"][sl]).sum() / frames),
                "DIST_m": float(m["extra_m"][sl].sum() / m["labels"][sl].sum()),
            }
            results.append({"weights": s, **pooled, "objective": pooled_objective(pooled)})
        best = min(results, key=lambda r: r["objective"])
        log(f"{len(results)}/{len(settings)} settings, {time.perf_counter() - t0:.0f}s, best objective "
            f"{best['objective']:.4f} (OCC {best['OCC']:.3f} INT {best['INT']:.3f} DIST {best['DIST_m']:.2f})")
    best = min(results, key=lambda r: r["objective"])
    return {"dataset": dataset.name, "scenes": scene_ids, "seed": seed, "num_settings": len(settings),
            "objective": "OCC + INT + 0.01 * DIST_m", "best": best, "results": results,
            "wall_s": time.perf_counter() - t0}


def main(argv=None) -> None:
    import argparse

    from rllabel.data import load_dataset

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--dataset", default="nba")
    p.add_argument("--settings", type=int, default=256)
    p.add_argument("--per-batch", type=int, default=32)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="write the search record as JSON here")
    args = p.parse_args(argv)
    record = tune(load_dataset(args.dataset), args.settings, args.per_batch, args.seed)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(record, f, indent=1)
    print(json.dumps(record["best"], indent=1))


if __name__ == "__main__":
    main()
