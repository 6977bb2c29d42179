"""Warm start: imitate the tuned force baseline before PPO (as CrowdNav warm-starts from a classic planner).

The force baseline is played on the train scenes; the actor learns to reproduce its actions (regression of
the deterministic action, tanh(loc), on the force action) and the critic learns the discounted return of
the force baseline's rewards, so PPO starts from a competent policy and a calibrated value function
instead of from random labels.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from rllabel.baselines.force import TUNED, ForceBaseline
from rllabel.envs import split_indices
from rllabel.envs.config import DECISION_PERIOD
from rllabel.envs.rollout import DecisionLog, discounted_returns, rollout
from rllabel.envs.factory import make_world
from rllabel.profiles import profile
from rllabel.training.imitation import fit_actor_critic


def collect_force_demos(dataset, env_cfg, gamma: float, repeats: int = 1, seed: int = 0):
    """Observations, force actions and discounted returns of every controlled agent-decision."""
    ids = split_indices(dataset, "train")
    scenes = [dataset.scenes[i] for i in ids] * repeats
    world = make_world(scenes, dataset.kind, env_cfg, seed=seed)
    if env_cfg.residual_force:
        # The residual environment already applies the force baseline: zero corrections reproduce it, and
        # imitating zero keeps the actor where it starts (the value regression is what is wanted).
        policy = _ZeroCorrection()
    else:
        policy = ForceBaseline(env_cfg, TUNED[profile(dataset).key])
    log = DecisionLog()
    rollout(world, policy, [log], scene_ids=np.arange(world.num_envs))
    valid = log.stacked("agent_mask")
    ret = discounted_returns(log.stacked("reward"), valid, gamma)
    out = {name: torch.from_numpy(log.stacked(key)[valid]) for name, key in (
        ("own", "own"), ("neighbours", "neighbours"), ("neighbour_mask", "neighbour_mask"), ("action", "action"))}
    out["return"] = torch.from_numpy(ret[valid])
    return out


def observation_stats(dataset, env_cfg, seed: int = 0) -> tuple[torch.Tensor, ...]:
    """Per-feature mean and standard deviation of the own and the neighbour features that a policy sees,
    over the controlled labels (and their real neighbours) of one pass of the tuned force baseline over the
    train scenes: the fixed input standardisation of ``ModelConfig.input_norm``. The force baseline moves
    the labels about as a trained policy does, unlike labels left above their objects."""
    demos = collect_force_demos(dataset, env_cfg, gamma=0.0, seed=seed)
    own = demos["own"].double()
    nb = demos["neighbours"][demos["neighbour_mask"]].double()
    return (own.mean(0).float(), own.std(0).float(), nb.mean(0).float(), nb.std(0).float())


class _ZeroCorrection:
    output, control_period, square_half, name = "action", DECISION_PERIOD, None, "zero-correction"

    def reset(self, num_envs: int, num_slots: int) -> None:
        pass

    def __call__(self, obs, view):
        return np.zeros(view.offsets.shape)


def warm_start(dataset, actor, critic, env_cfg, gamma: float, updates: int, batch: int = 1024, lr: float = 1e-3,
               seed: int = 0, log=print) -> dict:
    """Behaviour cloning of the force baseline (actor) and return regression (critic), in place."""
    t0 = time.perf_counter()
    demos = collect_force_demos(dataset, env_cfg, gamma, seed=seed)
    progress: dict = {}
    summary = {"samples": demos["own"].shape[0]}
    try:
        fit_actor_critic(actor, critic, demos, demos["action"], updates, batch, lr, seed, log, progress, "warm start")
    except KeyboardInterrupt:  # the caller saves the weights so far; the finished updates are counted
        done = progress.pop("updates", 0)
        return {**summary, "updates": done, "wall_s": time.perf_counter() - t0, "interrupted": True, **progress}
    progress.pop("updates", None)
    return {**summary, "updates": updates, "wall_s": time.perf_counter() - t0, **progress}
