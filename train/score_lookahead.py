"""Validation objective of the look-ahead planner beside the force baseline (README, the planner paragraph).

    python train/score_lookahead.py --dataset nba --split val                       # default search
    python train/score_lookahead.py --dataset nba --split val --horizon 10 --radii 0.33,1.0 [--oracle]
        [--path-penalty W]

Scores with the training loop's validation (``validation_score``'s pooling: OCC and INT per label-frame,
DIST per label, objective OCC + INT + 0.01 DIST), so the numbers compare with the runs' ``val/objective``.
"""

from __future__ import annotations

import argparse

import numpy as np

from rllabel.data import load_dataset
from rllabel.envs import config_for, split_indices
from rllabel.evaluation.quick import run_quick
from rllabel.envs.factory import make_world
from rllabel.experiments.lookahead import LookaheadPolicy, TeacherConfig
from rllabel.training.warm_start import _ZeroCorrection


def pooled(m: dict) -> dict:
    f = m["label_frames"].sum()
    out = {"OCC": float((m["OCC"] * m["label_frames"]).sum() / f), "INT": float((m["INT"] * m["label_frames"]).sum() / f),
           "DIST_m": float(m["extra_m"].sum() / m["labels"].sum())}
    out["objective"] = out["OCC"] + out["INT"] + 0.01 * out["DIST_m"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="nba")
    ap.add_argument("--split", default="val")
    ap.add_argument("--horizon", type=int, default=TeacherConfig.horizon)
    ap.add_argument("--radii", default=",".join(str(r) for r in TeacherConfig.radii))
    ap.add_argument("--path-penalty", type=float, default=TeacherConfig.path_penalty,
                    help="price of label motion relative to the object in the branches' reward (per metre)")
    ap.add_argument("--oracle", action="store_true", help="play the recording's future instead of constant velocity")
    args = ap.parse_args()
    ds = load_dataset(args.dataset)
    ids = split_indices(ds, args.split)
    world = make_world([ds.scenes[i] for i in ids], ds.kind, config_for(ds, residual_force=args.dataset))
    scenes = np.arange(len(ids))
    print("force", pooled(run_quick(world, _ZeroCorrection(), scenes)))
    setting = TeacherConfig(horizon=args.horizon, radii=tuple(float(r) for r in args.radii.split(",")),
                            prediction="recorded" if args.oracle else "constant-velocity",
                            path_penalty=args.path_penalty)
    planner = LookaheadPolicy(args.dataset, setting)
    planner.bind(world)
    print("lookahead", setting, pooled(run_quick(world, planner, scenes)))


if __name__ == "__main__":
    main()
