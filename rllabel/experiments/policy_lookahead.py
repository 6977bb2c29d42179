"""The look-ahead planner over a learned policy: the rollout algorithm with the actor as base policy and the
critic at the horizon (method ``lookahead-rl`` of ``rllabel eval --methods``).

Why: the reactive policies learn one step's reaction to what a label sees, and on scenes they never saw they
trade crossings for occlusions against the force baseline (docs/unseen.md); ``lookahead-lean``, which plans
over the force baseline and learns nothing, holds there. This method plans the same way over the learned
policy instead: at every decision each label tries a few changes to the actor's action (the actor's own action
plus corrections on a ring, and a brake), everyone else acts as the actor would, the branches play ``horizon``
decisions with the objects moving at constant velocity (what an AR system knows), and the critic's value of
the state reached closes each branch's discounted return. A label takes the change with the best team return
if it beats the actor's own action. It uses only the current state, like ``lookahead``, and is never used
instead of the reactive policy, only beside it: its cost per decision is the planner's times the actor's.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from rllabel.envs.config import DECISION_PERIOD
from rllabel.envs.rollout import FirstThenStill, rollout
from rllabel.envs.world import LabelWorld
from rllabel.errors import RLLabelError
from rllabel.experiments.lookahead import TeacherConfig, brake_actions, predict_constant_velocity


class PolicyLookahead:
    """A placement method: the look-ahead planner with a trained rllabel policy as base policy.

    ``critic_weight`` scales the critic's value at the horizon (0: the branches' rewards alone). The return of
    a branch is discounted with the policy's training discount (``gamma`` of its checkpoint), the one its
    critic estimates.
    """

    output = "action"
    control_period = DECISION_PERIOD
    square_half = None

    def __init__(self, checkpoint, env_config, dataset_name: str, config: TeacherConfig = TeacherConfig(),
                 critic_weight: float = 1.0, name: str = "lookahead-rl"):
        from rllabel.models.policy import load_checkpoint, load_policy, make_critic

        self.config, self.name, self.critic_weight = config, name, float(critic_weight)
        self.policy = load_policy(checkpoint, env_config, name=name, dataset=dataset_name)
        self.env_overrides = dict(self.policy.env_overrides)
        state = load_checkpoint(checkpoint)
        train = (state.get("train") or {}).get("config") or {}
        self.gamma = float(train.get("gamma", 1.0))
        self.critic = None
        if self.critic_weight:
            if not state.get("critic"):
                raise RLLabelError(f"checkpoint {checkpoint} holds no critic; {name} values the horizon with it")
            from rllabel.models.config import ModelConfig

            dims = tuple(state["dims"])
            critic = make_critic(dims[0], dims[1], ModelConfig.from_dict(state["model"]))
            try:
                critic.load_state_dict(state["critic"])
            except RuntimeError as err:
                raise RLLabelError(f"the critic of {checkpoint} does not match its model: "
                                   f"{str(err).splitlines()[0][:160]}") from None
            self.critic = critic.module.eval()
        self.cand = config.candidates()[1:]  # the ring; the actor's own action is the branch everyone shares
        self.world: LabelWorld | None = None
        self.branch: LabelWorld | None = None

    def bind(self, world: LabelWorld) -> None:
        self.world = world
        k = len(self.cand) + (1 if self.config.brake else 0)
        self.per_env = 1 + world.num_slots * k
        # The branches price label motion as the planner does (RewardConfig.offset_path_penalty).
        cfg = replace(world.config, reward=replace(world.config.reward, offset_path_penalty=self.config.path_penalty))
        self.branch = LabelWorld(world.bank, world.kind, cfg, num_envs=world.num_envs * self.per_env, seed=0,
                                 nthread=world.nthread)

    def reset(self, num_envs: int, num_slots: int) -> None:
        pass

    @torch.no_grad()
    def act(self, obs) -> np.ndarray:
        """The actor's deterministic actions [B, M, 2] in [-1, 1]: what ``LearnedPolicy`` gives, without its
        TensorDict round trip (the branches ask for tens of thousands of labels' actions per decision)."""
        from rllabel.models.policy import actor_net, env_actions

        net = actor_net(self.policy.actor)
        if net.action_clip == 1.0:  # the tanh head's deterministic action goes through its distribution
            return self.policy(obs, None)
        out = np.zeros(obs.agent_mask.shape + (2,))
        live = obs.agent_mask  # the world moves only these labels; the others' actions are never read
        if live.any():
            loc, _ = net(*_live_inputs(obs))
            out[live] = env_actions(loc.numpy().astype(float), self.policy.action_clip)
        return out

    @torch.no_grad()
    def values(self, obs) -> np.ndarray:
        """The critic's value [B, M] of every controlled label's observation (0 for the other slots)."""
        out = np.zeros(obs.agent_mask.shape)
        if obs.agent_mask.any():
            out[obs.agent_mask] = self.critic(*_live_inputs(obs))[..., 0].numpy().astype(float)
        return out

    def plan(self) -> tuple[np.ndarray, np.ndarray]:
        """Actions [B, M, 2] for the bound world's current decision and each label's return gain [B, M] over
        the actor's own action."""
        w, br, cfg = self.world, self.branch, self.config
        if w is None:
            raise RuntimeError("PolicyLookahead.bind(world) must be called before it acts")
        b, m = w.num_envs, w.num_slots
        base = self.act(w.obs)  # [B, M, 2]
        cand = np.clip(base[:, :, None] + self.cand[None, None], -1.0, 1.0)  # [B, M, C, 2]
        if cfg.brake:
            cand = np.concatenate([cand, brake_actions(w)[:, :, None]], 2)
        k = cand.shape[2]
        src = np.repeat(np.arange(b), self.per_env)
        br.copy_from(w, src)
        if cfg.prediction == "constant-velocity":
            predict_constant_velocity(br, w, src, cfg.horizon)
        first = np.repeat(base[:, None], self.per_env, 1)  # copy 0: everyone on the actor
        for i in range(m):
            first[:, 1 + i * k:1 + (i + 1) * k, i] = cand[:, i]
        ret = self._returns(first.reshape(b * self.per_env, m, 2)).reshape(b, self.per_env)
        gains = (ret[:, 1:] - ret[:, :1]).reshape(b, m, k)
        best = gains.argmax(-1)
        best_gain = np.take_along_axis(gains, best[..., None], -1)[..., 0]
        choice = np.take_along_axis(cand, best[..., None, None], 2)[:, :, 0]
        take = (best_gain > 0) & w.obs.agent_mask
        return np.where(take[..., None], choice, base), np.where(take, best_gain, 0.0)

    def _returns(self, first: np.ndarray) -> np.ndarray:
        """Discounted team return [N] of every branch: ``first`` now, the actor after, the critic at the end."""
        br, horizon = self.branch, self.config.horizon
        ret = np.zeros(br.num_envs)
        alive = np.ones(br.num_envs, bool)

        def add(world, step) -> None:
            ret[:] += self.gamma ** step.index * step.result.reward.sum(1) * step.live
            # A constant-velocity branch ends at its horizon by construction; only a recording's end is an end.
            at_horizon = self.config.prediction == "constant-velocity" and step.index == horizon - 1
            alive[:] = step.live if at_horizon else step.live & ~step.done

        steps = rollout(br, FirstThenStill(first, then=self.act), [add], max_steps=horizon)
        if self.critic is not None and alive.any():
            value = (self.values(br.obs) * br.obs.agent_mask).sum(1)
            ret += self.critic_weight * self.gamma ** steps * value * alive
        return ret

    def __call__(self, obs, view) -> np.ndarray:
        return self.plan()[0]


def _live_inputs(obs) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The network inputs of the controlled labels only ([K, ...]): the encoder reads each label on its own."""
    live = obs.agent_mask
    return (torch.as_tensor(obs.self_features[live], dtype=torch.float32),
            torch.as_tensor(obs.neighbours[live], dtype=torch.float32), torch.as_tensor(obs.neighbour_mask[live]))


POLICY_LOOKAHEAD_METHODS = {
    "lookahead-rl": {"critic_weight": 1.0},
    "lookahead-rl-nocritic": {"critic_weight": 0.0},
}
"""The planner over a learned policy by method name (each ``NAME=CKPT``): the search and the path price of
``lookahead-lean``, with the critic at the horizon or without it."""
