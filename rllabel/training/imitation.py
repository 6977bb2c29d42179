"""Behaviour cloning with a value regression: the one fit behind the warm start and the distillation.

Both start PPO from a demonstrator: the warm start imitates the tuned force baseline, the distillation the
look-ahead teacher. In both the actor's deterministic action is regressed on the demonstrator's action and
the critic on the discounted returns of the executed actions, so that PPO begins from a competent policy
and a value function calibrated to it. One implementation keeps the two identical (same optimiser, same
clipping, same sampling) and lets a change to the fit reach both.
"""

from __future__ import annotations

import torch

TARGET_CLIP = 0.97
"""Demonstrated actions are clipped inside (-1, 1) before the regression: with the tanh head an action of
+-1 is reached only at an infinite pre-activation, and regressing on it would drive the weights without bound."""


def fit_actor_critic(actor, critic, data: dict, target: torch.Tensor, updates: int, batch: int = 1024,
                     lr: float = 1e-3, seed: int = 0, log=None, progress: dict | None = None,
                     name: str = "imitation") -> dict:
    """Regress ``actor``'s deterministic action on ``target`` and ``critic`` on ``data['return']``, in place.

    Args:
        actor, critic: the TorchRL actor (``ProbabilisticActor``) and critic (``ValueOperator``).
        data: 'own', 'neighbours', 'neighbour_mask' observations and 'return' [N] of N agent-decisions.
        target: [N, 2] demonstrated actions.
        log: called with a progress line five times over the fit (None: quiet).
        progress: a dict updated after every step with 'bc_mse', 'value_mse' and 'updates', so that a caller
            interrupted mid-fit (Ctrl-C) knows how far it got; it is also what is returned.

    Returns:
        ``progress``: the last step's action MSE, scaled value MSE and the number of updates done.
    """
    actor_net, critic_net = actor.module[0].module, critic.module  # TensorDictModule -> ActorNet
    params = list(actor_net.parameters()) + list(critic_net.parameters())
    opt = torch.optim.Adam(params, lr=lr)
    n = data["own"].shape[0]
    target = target.clamp(-TARGET_CLIP, TARGET_CLIP)
    ret = data["return"][:, None]
    ret_scale = float(ret.abs().mean()) + 1e-6  # returns are large and of either sign: a unit-scale loss
    gen = torch.Generator().manual_seed(seed)
    progress = {} if progress is None else progress
    for u in range(updates):
        idx = torch.randint(0, n, (min(batch, n),), generator=gen)
        obs = data["own"][idx], data["neighbours"][idx], data["neighbour_mask"][idx]
        loc, _ = actor_net(*obs)
        bc = ((actor_net.mean_action(loc) - target[idx]) ** 2).mean()
        vl = (((critic_net(*obs) - ret[idx]) / ret_scale) ** 2).mean()
        opt.zero_grad()
        (bc + vl).backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        progress.update({"bc_mse": float(bc.detach()), "value_mse": float(vl.detach()), "updates": u + 1})
        if log is not None and (u + 1) % max(1, updates // 5) == 0:
            log(f"{name} {u + 1}/{updates}: action MSE {progress['bc_mse']:.4f}, "
                f"value MSE (scaled) {progress['value_mse']:.4f}")
    return progress
