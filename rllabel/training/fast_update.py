"""PPO's clipped loss on plain tensors: TorchRL's ``ClipPPOLoss`` numbers for rllabel's recipe, less its upkeep.

Why: at the shipped width (64/128) and minibatch (256) a PPO minibatch step is small, and part of its time
is not arithmetic but ``ClipPPOLoss``'s per-call upkeep (a TensorDict clone, parameter swapping, the
distribution object and its argument checks, logging statistics: ESS, KL, clip fractions, ratios,
explained variance, a finiteness check of the entropy) and the minibatch's TensorDict indexing
(``eval/update_profile.py`` measures it). Here the same loss is computed from the same networks and
parameters on plain tensors: the actor's loc and scale, the Gaussian's log-probability and entropy with
``torch.distributions.Normal``'s own formulas, the ratio clipped per component in log space, the squared
(or smooth-L1) value loss, optionally clipped, each averaged as ``ClipPPOLoss`` averages it. A test checks the
losses and every gradient against ``ClipPPOLoss``. The coefficients are read from the ``ClipPPOLoss``
module each call, so the schedules the trainer sets on it (clip epsilon, entropy weight) apply unchanged.

Only the recipe's configuration is covered: the 'clipped-normal' head with the per-component ratio, no
advantage normalisation inside the loss, the behaviour policy as the proximal one. :func:`supports` says
whether a loss module is of that kind; anything else should keep calling ``ClipPPOLoss``.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from tensordict import TensorDict

from rllabel.models.policy import ACTION, NEIGH, NMASK, OWN, VALUE, actor_net

LOG_PROB = ("agents", "action_log_prob")
ADVANTAGE, RETURNS = ("agents", "advantage"), ("agents", "value_target")
BUFFER_KEYS = (OWN, NEIGH, NMASK, ACTION, LOG_PROB, VALUE, ADVANTAGE, RETURNS)
"""The buffer's entries the loss reads, in :func:`buffer_tensors`' order."""
LOSS_TERMS = ("loss_objective", "loss_critic", "loss_entropy")
_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def supports(loss) -> bool:
    """Whether ``loss`` (a ``ClipPPOLoss``) computes what :func:`clipped_ppo_loss` computes."""
    head = loss.actor_network.module[-1]  # the ProbabilisticActor's distribution module
    dist = getattr(head, "distribution_class", None)
    return (dist is torch.distributions.Normal and not getattr(head, "distribution_kwargs", {})
            and not loss.normalize_advantage
            and getattr(loss, "advantage_norm", None) is None and not getattr(loss, "delay_actor", False)
            and getattr(loss, "max_importance_ratio", None) is None and not getattr(loss, "_asymmetric_clip", False)
            and loss.loss_critic_type in ("l2", "smooth_l1") and getattr(loss, "reduction", "mean") == "mean"
            and loss.entropy_bonus and getattr(loss, "_entropy_coeff_map", None) is None)


def buffer_tensors(samples: TensorDict) -> tuple[torch.Tensor, ...]:
    """The update's samples as plain tensors (:data:`BUFFER_KEYS`), gathered once per update."""
    return tuple(samples.get(k) for k in BUFFER_KEYS)


def clipped_ppo_loss(loss, batch: tuple[torch.Tensor, ...]) -> dict[str, torch.Tensor]:
    """``ClipPPOLoss``'s three loss terms (scalars, with gradients) for a minibatch of :func:`buffer_tensors`."""
    own, neighbours, mask, action, old_log_prob, old_value, advantage, returns = batch
    loc, scale = actor_net(loss.actor_network)(own, neighbours, mask)
    # torch.distributions.Normal's log_prob and entropy, as the actor's distribution computes them.
    log_prob = -((action - loc) ** 2) / (2 * scale ** 2) - scale.log() - _LOG_SQRT_2PI
    log_weight = (log_prob - old_log_prob).unsqueeze(-1)  # one ratio per action component: [B, A, 1]
    adv = advantage.reshape(advantage.shape[0], 1, 1).expand_as(log_weight)
    eps = loss.clip_epsilon
    gain1 = log_weight.exp() * adv
    gain2 = log_weight.clamp((-eps).log1p(), eps.log1p()).exp() * adv
    gain = torch.stack([gain1, gain2], -1).min(dim=-1).values  # ties give their gradient to gain1, as TorchRL
    entropy = (0.5 + 0.5 * math.log(2 * math.pi) + torch.log(scale)).unsqueeze(-1)
    value = loss.critic_network.module(own, neighbours, mask)
    distance = F.mse_loss if loss.loss_critic_type == "l2" else F.smooth_l1_loss
    value_loss = distance(returns, value, reduction="none")
    if loss.clip_value is not None:  # the worse of the plain and the clipped prediction (ML-Agents' trust region)
        clipped = old_value + (value - old_value).clamp(-loss.clip_value, loss.clip_value)
        value_loss = torch.maximum(value_loss, distance(returns, clipped, reduction="none"))
    coef = loss.critic_coeff if loss.critic_coeff is not None else 1.0
    return {"loss_objective": (-gain).mean(), "loss_critic": (coef * value_loss).mean(),
            "loss_entropy": (-loss.entropy_coeff * entropy).mean()}


def minibatch_step(loss, optim, batch: tuple[torch.Tensor, ...], rows: torch.Tensor,
                   max_grad_norm: float = 0.0) -> dict[str, float]:
    """One gradient step on the ``rows`` of ``batch``, as the trainer's loop does it with ``ClipPPOLoss``."""
    lv = clipped_ppo_loss(loss, tuple(t[rows] for t in batch))
    total = lv["loss_objective"] + lv["loss_critic"] + lv["loss_entropy"]
    optim.zero_grad()
    total.backward()
    if max_grad_norm:
        torch.nn.utils.clip_grad_norm_(loss.parameters(), max_grad_norm)
    optim.step()
    return {k: float(lv[k].detach()) for k in LOSS_TERMS}


def ppo_epochs(loss, optim, samples: TensorDict, epochs: int, minibatch: int, max_grad_norm: float = 0.0) -> dict:
    """``epochs`` passes of shuffled minibatch steps over ``samples`` (advantages already normalised); the
    mean of each loss term and the number of steps, as the trainer's loop reports them."""
    batch = buffer_tensors(samples)
    n = batch[0].shape[0]
    stats, updates = {k: 0.0 for k in LOSS_TERMS}, 0
    for _ in range(epochs):
        perm = torch.randperm(n).to(batch[0].device)  # the trainer's random stream, on any device
        for s in range(0, n, minibatch):
            for k, v in minibatch_step(loss, optim, batch, perm[s:s + minibatch], max_grad_norm).items():
                stats[k] += v
            updates += 1
    return {"updates": updates, **{k: v / max(updates, 1) for k, v in stats.items()}}
