"""Refit a fresh actor offline on a distillation's saved data with other targets (README, ablation 11).

    python train/refit_distilled.py runs/RUN/distill.pt --target argmax|soft|weighted [--tau T]
        [--updates 900] [--width 32/64]

``argmax``: the teacher's chosen correction (what ``rllabel train --teacher-passes`` fits); ``soft``: the
candidates weighted by the softmax of their gains over temperature T (zero correction at gain 0);
``weighted``: the chosen correction, each sample weighted by 1 + gain / T. Prints the validation
objective three times during the fit. The README's refits used the data saved after the first pass of
``runs/nba-distill-cv-seed0`` (``distill.pt`` at that point).
"""

from __future__ import annotations

import argparse

import torch

from rllabel.data import load_dataset
from rllabel.envs import config_for, make_env, split_indices
from rllabel.models.policy import ModelConfig, dims_from_env, make_actor
from rllabel.training.ppo import validation_score


def targets(data: dict, mode: str, tau: float) -> tuple[torch.Tensor, torch.Tensor]:
    n = data["own"].shape[0]
    if mode == "soft":
        gains = torch.cat([torch.zeros(n, 1), data["candidate_gains"]], 1)
        cands = torch.cat([torch.zeros(n, 1, 2), data["candidates"]], 1)
        return (torch.softmax(gains / tau, 1)[..., None] * cands).sum(1), torch.ones(n)
    if mode == "weighted":
        return data["target"], 1 + data["gain"] / tau
    return data["target"], torch.ones(n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("distill_file")
    ap.add_argument("--target", choices=["argmax", "soft", "weighted"], default="argmax")
    ap.add_argument("--tau", type=float, default=1.0)
    ap.add_argument("--updates", type=int, default=900)
    ap.add_argument("--width", default="32/64")
    ap.add_argument("--dead-band", type=float, default=0.1)
    args = ap.parse_args()
    ds = load_dataset("nba")
    cfg = config_for(ds, residual_force="nba", residual_dead_band=args.dead_band)
    dims = dims_from_env(make_env(ds, "train", num_envs=1, config=cfg))
    data = torch.load(args.distill_file, weights_only=True)["data"]
    target, weight = targets(data, args.target, args.tau)
    target = target.clamp(-0.97, 0.97)
    embed, hidden = map(int, args.width.split("/"))
    torch.manual_seed(0)
    actor = make_actor(*dims, ModelConfig(embed=embed, hidden=hidden, init_log_std=-3.0))
    net = actor.module[0].module
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)
    n = data["own"].shape[0]
    for u in range(args.updates):
        idx = torch.randint(0, n, (1024,), generator=gen)
        loc, _ = net(data["own"][idx], data["neighbours"][idx], data["neighbour_mask"][idx])
        loss = (((torch.tanh(loc) - target[idx]) ** 2).sum(-1) * weight[idx]).mean() / 2
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        if (u + 1) % max(1, args.updates // 3) == 0:
            v = validation_score(ds, actor, cfg, split_indices(ds, "val"))
            print(f"{args.target} tau={args.tau} {args.width} update {u + 1}: loss {float(loss.detach()):.4f} "
                  f"validation {v['objective']:.4f} (OCC {v['OCC']:.4f} INT {v['INT']:.4f} DIST {v['DIST_m']:+.2f})")


if __name__ == "__main__":
    main()
