"""How much of the look-ahead planner's gain can the actor's network learn to predict? (README, ablation 13)

    python train/imitability.py runs/RUN/distill.pt --head q|class [--width 32/64] [--updates 3000]
        [--fraction F] [--samples-per-pass 24000]

Why: distilling the planner into the actor (ablation 11) left the actor at the force baseline's level.
This separates "the network cannot learn the planner's choices from what it observes" from "the
distillation loop is wrong" by fitting the encoder offline on a distillation's saved data and measuring,
on held-out scenes, the share of the planner's gain that acting on the fit would keep.

Each saved pass holds the train scenes in order, so the last quarter of every pass (the last scenes) is
held out and the rest (optionally only its first ``fraction``) is fitted. Newer files name each sample's
scene (``scene``; ``train/collect_planner_data.py`` also its original scene, ``group``); then the last
quarter of the (original) scenes is held out, together with their mirrored and reversed copies. Heads:

* ``q``: regress every candidate's gain (Huber loss, gains divided by their mean magnitude); act on the
  best predicted candidate when its predicted gain exceeds a margin, else keep the force action;
* ``class``: cross-entropy on the planner's choice (class 0: keep the force action).

Printed per check: ``captured`` = mean gain of the chosen candidates / mean gain of the planner's own
choices (1 = as good as the planner, 0 = no better than the force baseline, < 0 = worse), and the share
of decisions where the fit deviates from the force action.
"""

from __future__ import annotations

import argparse
import time

import torch
from torch import nn

from rllabel.models.encoder import NeighbourEncoder


def captured(scores: torch.Tensor, gains0: torch.Tensor, margin: float) -> tuple[float, float]:
    """Captured share of the best gain and deviation rate when acting on ``scores`` [n, 1 + C]."""
    pick = scores.argmax(1)
    pick = torch.where(scores.gather(1, pick[:, None])[:, 0] > scores[:, 0] + margin, pick, torch.zeros_like(pick))
    got = gains0.gather(1, pick[:, None]).mean()
    return float(got / gains0.max(1).values.mean()), float((pick > 0).float().mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("distill_file")
    ap.add_argument("--head", choices=["q", "class"], default="q")
    ap.add_argument("--width", default="32/64")
    ap.add_argument("--updates", type=int, default=3000)
    ap.add_argument("--fraction", type=float, default=1.0, help="share of the fitting samples used")
    ap.add_argument("--samples-per-pass", type=int, default=24000, help="samples of one pass (the run's log says)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    data = torch.load(args.distill_file, weights_only=True)["data"]
    gains = data["candidate_gains"]
    n, c = gains.shape
    gains0 = torch.cat([torch.zeros(n, 1), gains], 1)  # candidate 0: keep the force action
    scale = float(gains.abs().mean()) + 1e-9
    idx = torch.arange(n)
    scene_of = data.get("group", data.get("scene"))  # original scene (augmented copies share it), else scene
    if scene_of is not None:
        groups = torch.unique(scene_of)
        held = torch.isin(scene_of, groups[int(0.75 * len(groups)):])
    else:  # files saved before samples named their scene: every pass holds the train scenes in order
        held = (idx % args.samples_per_pass) >= int(0.75 * args.samples_per_pass)
    fit_ids, held_ids = idx[~held], idx[held]
    fit_ids = fit_ids[: int(len(fit_ids) * args.fraction)]
    choice = torch.where(gains0.max(1).values > 0, gains0.argmax(1), torch.zeros(n, dtype=torch.long))
    q = torch.quantile(gains0.max(1).values, torch.tensor([0.5, 0.9, 0.99]))
    print(f"{n:,} samples ({len(fit_ids):,} fitted, {len(held_ids):,} held out); the planner deviates in "
          f"{float((choice > 0).float().mean()):.0%}; its gain: mean {float(gains0.max(1).values.mean()):.3f}, "
          f"median {float(q[0]):.3f}, 90% {float(q[1]):.3f}, 99% {float(q[2]):.3f}", flush=True)

    embed, hidden = map(int, args.width.split("/"))
    encoder = NeighbourEncoder(data["own"].shape[-1], data["neighbours"].shape[-1], embed, 4, hidden, 2)
    head = nn.Linear(hidden, c if args.head == "q" else c + 1)
    params = list(encoder.parameters()) + list(head.parameters())
    opt = torch.optim.Adam(params, lr=1e-3)

    def scores(ids: torch.Tensor) -> torch.Tensor:
        """[n, 1 + C] scores of keeping the force action and of each candidate."""
        with torch.no_grad():
            out = torch.cat([head(encoder(data["own"][j], data["neighbours"][j], data["neighbour_mask"][j]))
                             for j in ids.split(8192)])
        return torch.cat([torch.zeros(len(ids), 1), out * scale], 1) if args.head == "q" else out

    margins = (0.0, 0.5 * scale) if args.head == "q" else (0.0,)
    t0 = time.perf_counter()
    for u in range(args.updates):
        j = fit_ids[torch.randint(0, len(fit_ids), (1024,))]
        out = head(encoder(data["own"][j], data["neighbours"][j], data["neighbour_mask"][j]))
        if args.head == "q":
            loss = nn.functional.smooth_l1_loss(out, gains[j] / scale)
        else:
            loss = nn.functional.cross_entropy(out, choice[j])
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        if (u + 1) % max(1, args.updates // 3) == 0:
            s_fit, s_held = scores(fit_ids[:20_000]), scores(held_ids)
            parts = []
            for m in margins:
                (cf, df), (ch, dh) = captured(s_fit, gains0[fit_ids[:20_000]], m), captured(s_held, gains0[held_ids], m)
                parts.append(f"margin {m / scale:.1f}: captured fitted {cf:+.3f} held-out {ch:+.3f} "
                             f"(deviates {df:.0%} / {dh:.0%})")
            print(f"{args.head} {args.width} fraction {args.fraction} update {u + 1}: loss {float(loss.detach()):.3f}; "
                  + "; ".join(parts) + f" [{time.perf_counter() - t0:.0f} s]", flush=True)


if __name__ == "__main__":
    main()
