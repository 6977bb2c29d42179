"""Learning curves of PPO runs against the yardsticks, all scored the same way.

Every point of a run's curve is a deterministic evaluation with every label controlled (written by
``rllabel train`` into ``progress.csv``): the faithful reward per label-decision on the train scenes
(``train_scenes/reward``) and the validation OCC / INT / DIST. The yardsticks (no management, the tuned
force baseline, the authors' trained policy) are scored by the same function (``method_score``) on the same
scenes and drawn as horizontal lines.

    MUJOCO_GL=egl .venv/bin/python train/learning_curve.py --dataset nba \
        --run recipe=runs/curve-nba-recipe --run legacy=runs/curve-nba-legacy --out docs/learning_curve_nba
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from dataclasses import replace
from pathlib import Path

YARDSTICKS = ("no", "force", "authors")


def yardsticks(dataset_name: str) -> dict:
    """Faithful reward per label-decision (train scenes) and validation metrics of the reference methods."""
    from rllabel.data import load_dataset
    from rllabel.envs import config_for, split_indices
    from rllabel.evaluation.harness import make_policy
    from rllabel.training.ppo import faithful_config, method_score

    ds = load_dataset(dataset_name)
    cfg = faithful_config(config_for(ds))
    train_ids, val_ids = split_indices(ds, "train"), split_indices(ds, "val")
    out = {}
    for name in YARDSTICKS:
        policy = make_policy(name, cfg, ds.name, None, ds.scenes)  # run_quick resets it before each split
        method_cfg = replace(cfg, **getattr(policy, "env_overrides", {}))
        val = method_score(ds, policy, method_cfg, val_ids)
        val["train_reward"] = method_score(ds, policy, method_cfg, train_ids)["reward"]
        out[name] = val
        print(f"{name}: train reward {val['train_reward']:+.4f}  val OCC {val['OCC']:.3f} INT {val['INT']:.3f} "
              f"DIST {val['DIST_m']:+.2f} objective {val['objective']:.4f}", file=sys.stderr)
    return out


def read_run(folder: Path) -> list[dict]:
    rows = list(csv.DictReader(open(folder / "progress.csv")))
    return [r for r in rows if r.get("train_scenes/reward")]


def plot(runs: dict, refs: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("train_scenes/reward", "train_reward", "faithful reward per label-decision (train scenes)"),
              ("val/OCC", "OCC", "validation OCC"), ("val/INT", "INT", "validation INT"),
              ("val/DIST_m", "DIST_m", "validation DIST (m)")]
    fig, axes = plt.subplots(1, 4, figsize=(18, 4))
    colours = {"no": "0.6", "force": "tab:orange", "authors": "tab:red"}
    for ax, (key, ref_key, label) in zip(axes, panels):
        for name, rows in runs.items():
            ax.plot([int(r["step"]) / 1e6 for r in rows], [float(r[key]) for r in rows], marker="o", ms=3, label=name)
        for name, v in refs.items():
            ax.axhline(v[ref_key], color=colours.get(name, "k"), ls="--", lw=1, label=f"{name} {v[ref_key]:+.3f}")
        ax.set_xlabel("agent-steps (millions)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="nba")
    ap.add_argument("--run", action="append", default=[], metavar="NAME=DIR")
    ap.add_argument("--out", required=True, help="output path without extension (.png, .json and .md are written)")
    ap.add_argument("--refs", default=None, help="a yardsticks JSON written before (skips re-scoring them)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    refs = json.loads(Path(args.refs).read_text()) if args.refs else yardsticks(args.dataset)
    runs = {}
    for spec in args.run:
        name, _, folder = spec.partition("=")
        runs[name] = read_run(Path(folder))
    plot(runs, refs, out.with_suffix(".png"), f"{args.dataset.upper()}: PPO learning curves (deterministic, all labels)")
    lines = [f"| run | step | wall (min) | train reward | val OCC | val INT | val DIST (m) | val objective | critic EV |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, rows in runs.items():
        for r in rows:
            lines.append(f"| {name} | {int(r['step']):,} | {float(r['wall_s']) / 60:.1f} | {float(r['train_scenes/reward']):+.4f} | "
                         f"{float(r['val/OCC']):.3f} | {float(r['val/INT']):.3f} | {float(r['val/DIST_m']):+.2f} | "
                         f"{float(r['val/objective']):.4f} | {float(r.get('train/explained_variance') or 'nan'):.2f} |")
    for name, v in refs.items():
        lines.append(f"| {name} (yardstick) | | | {v['train_reward']:+.4f} | {v['OCC']:.3f} | {v['INT']:.3f} | "
                     f"{v['DIST_m']:+.2f} | {v['objective']:.4f} | |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps({"yardsticks": refs}, indent=1) + "\n")
    print(f"wrote {out}.png, .md and .json", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
