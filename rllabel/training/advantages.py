"""GAE over a collected batch, with the critic evaluated only where its value is used.

TorchRL's ``GAE`` runs the critic on every slot of the observation and of the next observation: for a
batch [B, T, M] that is 2 x B x T x M forward passes, although padded and uncontrolled slots never enter the
loss, and the next observation of step t is the observation of step t + 1 unless the scene was reset in
between. Measured on the NBA recipe run (curriculum at 3 of 10 labels), TorchRL's GAE took 22-26 s of a
62 s update. Here the critic runs once on the controlled agents' observations and only on the next
observations that cannot be read from the following step (the batch's last step, a reset after the step, a
label that is not controlled at the next step). The advantages are then TorchRL's own
``generalized_advantage_estimate`` on those values, identical to ``GAE`` on the entries the loss reads
(a test checks it).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.objectives.value.functional import generalized_advantage_estimate

from rllabel.models.policy import ACTION, NMASK, NEIGH, OWN, VALUE

KEYS = dict(action=ACTION, sample_log_prob=("agents", "action_log_prob"), value=VALUE,
            reward=("agents", "reward"), done=("agents", "done"), terminated=("agents", "terminated"),
            advantage=("agents", "advantage"), value_target=("agents", "value_target"))
"""Where PPO's loss and the advantage estimates read and write in rllabel's tensordicts."""

def torchrl_gae(critic, gamma: float, lmbda: float):
    """TorchRL's own ``GAE`` on rllabel's keys: the reference :func:`masked_gae` is checked and timed against."""
    from torchrl.objectives.value import GAE

    # vmap over the critic has no batching rule for CPU attention kernels and falls back to a slow loop.
    gae = GAE(gamma=gamma, lmbda=lmbda, value_network=critic, average_gae=False, deactivate_vmap=True)
    gae.set_keys(**{k: v for k, v in KEYS.items()
                    if k in ("advantage", "value_target", "value", "reward", "done", "terminated")})
    return gae


CHUNK = 16384
"""Rows per critic call (bounds the memory of the attention over a large buffer)."""


@torch.no_grad()
def critic_values(critic, obs: TensorDict, rows: torch.Tensor) -> torch.Tensor:
    """The critic's value [n, 1] of the ``rows`` (a bool index over obs's batch) of an observation tensordict."""
    net = critic.module
    own, neigh, nmask = obs[OWN[2:]][rows], obs[NEIGH[2:]][rows], obs[NMASK[2:]][rows]
    out = [net(own[s:s + CHUNK], neigh[s:s + CHUNK], nmask[s:s + CHUNK])
           for s in range(0, own.shape[0], CHUNK)]
    return torch.cat(out) if out else torch.zeros(0, 1)


@torch.no_grad()
def masked_gae(data: TensorDict, critic, gamma: float, lmbda: float) -> None:
    """Write ``("agents", "state_value" | "advantage" | "value_target")`` into ``data`` [B, T] in place.

    Entries of agents outside ``("agents", "mask")`` are zero (the loss never reads them).
    """
    mask = data["agents", "mask"]  # [B, T, M]
    obs, nxt = data["agents", "observation"], data["next", "agents", "observation"]
    reward = data["next", "agents", "reward"]
    done = data["next", "agents", "done"]
    term = data["next", "agents", "terminated"]
    value = torch.zeros(mask.shape + (1,))
    value[mask] = critic_values(critic, obs, mask)
    # The next observation of step t is step t + 1's observation unless the scene was reset after t.
    env_reset = data["next", "done"].reshape(mask.shape[:2])  # [B, T]
    shift_ok = torch.zeros_like(mask)
    shift_ok[:, :-1] = (~env_reset[:, :-1]).unsqueeze(-1) & mask[:, 1:]
    needed = mask & ~term.squeeze(-1)  # terminal steps do not bootstrap
    next_value = torch.zeros_like(value)
    next_value[:, :-1] = torch.where(shift_ok[:, :-1, :, None], value[:, 1:], 0.0)
    recompute = needed & ~shift_ok
    if recompute.any():
        next_value[recompute] = critic_values(critic, nxt, recompute)
    next_value = torch.where(needed[..., None], next_value, 0.0)
    adv, target = generalized_advantage_estimate(gamma, lmbda, value, next_value, reward, done, term, time_dim=1)
    m = mask[..., None]
    data.set(VALUE, value)
    data.set(("agents", "advantage"), torch.where(m, adv, 0.0))
    data.set(("agents", "value_target"), torch.where(m, target, 0.0))
