"""Record the look-ahead planner's choices on the train scenes, for ``train/imitability.py`` (README, ablation 13).

    python train/collect_planner_data.py --dataset nba --out FILE [--neighbours K] [--augment mirror,reverse]

One pass over the train scenes with the planner (default search, constant-velocity prediction) driving,
as the first pass of ``rllabel train --teacher-passes`` without ``--dead-band``. ``--neighbours`` changes how many neighbours each
label observes (15 in the paper; 19 = every other label and object of an NBA scene), ``--augment`` adds the
mirrored and time-reversed copies of the train scenes (``rllabel.data.augment``). The planner's choices
do not depend on the observation, so runs that differ only in ``--neighbours`` visit the same states with
the same targets. The file holds ``{"data": ...}`` like a distillation's ``distill.pt``, plus ``group``:
the original train scene of every sample, so that a scene and its copies are held out together.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import torch

from rllabel.data import load_dataset
from rllabel.data.augment import augment_train_split
from rllabel.envs import config_for
from rllabel.experiments.distill import collect_teacher_pass
from rllabel.experiments.lookahead import TeacherConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="nba")
    ap.add_argument("--out", required=True)
    ap.add_argument("--neighbours", type=int, default=None)
    ap.add_argument("--augment", default="")
    args = ap.parse_args()
    ds = augment_train_split(load_dataset(args.dataset), tuple(k for k in args.augment.split(",") if k))
    cfg = config_for(ds, residual_force="stu" if ds.kind == "campus" else "nba")
    if args.neighbours:
        cfg = replace(cfg, observation=replace(cfg.observation, num_neighbours=args.neighbours))
    t0 = time.perf_counter()
    data = collect_teacher_pass(ds, cfg, TeacherConfig(prediction="constant-velocity"))
    origin = torch.tensor([ds.scenes[i].meta.get("augmented_from", i) for i in range(len(ds.scenes))])
    data["group"] = origin[data["scene"]]
    torch.save({"data": data}, args.out)
    print(f"{data['own'].shape[0]:,} samples from {len(set(data['scene'].tolist()))} scenes "
          f"({len(set(data['group'].tolist()))} originals), {cfg.observation.num_neighbours} neighbours, "
          f"{time.perf_counter() - t0:.0f} s -> {args.out}")


if __name__ == "__main__":
    main()
