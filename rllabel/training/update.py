"""One PPO update: TorchRL's ``ClipPPOLoss`` over minibatches of the collected agent-steps.

Split from the loop so that a reader sees the learning rule alone, and so that ``rllabel bench train`` can time
exactly what the trainer runs. The learner (actor, critic, loss, optimizer) lives on the training device; the
samples are moved there once per update.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict
from torchrl.objectives import ClipPPOLoss

from rllabel.training.advantages import KEYS
from rllabel.training.config import TrainConfig

LOSS_TERMS = ("loss_objective", "loss_critic", "loss_entropy")


@dataclass
class Learner:
    """The networks PPO updates, their loss and optimizer, and how the entropy weight is scaled."""

    actor: object
    critic: object
    loss: ClipPPOLoss
    optim: torch.optim.Optimizer
    entropy_per_component: float
    device: torch.device


def make_learner(actor, critic, cfg: TrainConfig, action_dim: int, device: torch.device) -> Learner:
    """ML-Agents' clipped PPO on rllabel's keys (per-component or joint ratio, clipped value loss)."""
    # ML-Agents weighs the entropy averaged over the action's components; TorchRL's IndependentNormal sums them.
    # With the per-component ratio, TorchRL averages both the surrogate and the entropy over the components
    # where ML-Agents sums the surrogate: halving the entropy weight keeps ML-Agents' balance between the two.
    entropy_per_component = 1.0 / action_dim if cfg.model.head == "clipped-normal" else 1.0
    loss = ClipPPOLoss(actor, critic, clip_epsilon=cfg.clip, entropy_coeff=cfg.entropy * entropy_per_component,
                       critic_coeff=cfg.value_coef, loss_critic_type=cfg.value_loss,
                       clip_value=cfg.clip if cfg.clip_value else None, normalize_advantage=False)
    loss.set_keys(**KEYS)
    loss.to(device)
    optim = torch.optim.Adam(loss.parameters(), lr=cfg.lr)
    return Learner(actor, critic, loss, optim, entropy_per_component, device)


def explained_variance(value: torch.Tensor, target: torch.Tensor) -> float:
    """1 - Var(target - value) / Var(target): how much of the return the critic explains (1 = all)."""
    var = float(target.var())
    return float("nan") if var == 0 else 1.0 - float((target - value).var()) / var


def set_schedules(learner: Learner, cfg: TrainConfig, sched: dict) -> None:
    """The learning rate, clip epsilon and entropy weight of this update."""
    for g in learner.optim.param_groups:
        g["lr"] = sched["lr"]
    learner.loss.clip_epsilon.fill_(sched["clip"])
    if cfg.clip_value:
        learner.loss.clip_value.fill_(sched["clip"])
    learner.loss.entropy_coeff.fill_(sched["entropy"] * learner.entropy_per_component)


def ppo_update(learner: Learner, samples: TensorDict, cfg: TrainConfig, sched: dict) -> dict:
    """``cfg.epochs`` passes of minibatch updates over ``samples`` (advantages normalised over the batch)."""
    samples = samples.to(learner.device)
    adv = samples["agents", "advantage"]
    samples.set(("agents", "advantage"), (adv - adv.mean()) / (adv.std() + 1e-8))
    set_schedules(learner, cfg, sched)
    ev = explained_variance(samples["agents", "state_value"], samples["agents", "value_target"])
    stats = {k: 0.0 for k in LOSS_TERMS}
    updates, n = 0, samples.shape[0]
    for _ in range(cfg.epochs):
        perm = torch.randperm(n)
        for s in range(0, n, cfg.minibatch):
            lv = learner.loss(samples[perm[s:s + cfg.minibatch]])
            total = lv["loss_objective"] + lv["loss_critic"] + lv["loss_entropy"]
            learner.optim.zero_grad()
            total.backward()
            if cfg.max_grad_norm:
                torch.nn.utils.clip_grad_norm_(learner.loss.parameters(), cfg.max_grad_norm)
            learner.optim.step()
            for k in stats:
                stats[k] += float(lv[k].detach())
            updates += 1
    return {"explained_variance": ev, **{k: v / max(updates, 1) for k, v in stats.items()}}
