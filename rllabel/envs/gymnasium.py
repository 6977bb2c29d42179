"""A Gymnasium single-label view of the task, for quick experiments with single-agent RL libraries.

One label per episode is the agent (a random label present at the scene's start); every other label follows a
named placement method (default ``no``: labels stay above their objects; ``force``: the tuned force baseline).
The episode ends when the agent's object leaves (terminated) or the recording ends (truncated).

    from rllabel.envs.gymnasium import SingleLabelEnv
    env = SingleLabelEnv("nba", others="force")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from rllabel.envs.pettingzoo import LabelPlacementParallelEnv
from rllabel.errors import RLLabelError


class SingleLabelEnv(gym.Env):
    """One label learns; the others follow ``others`` (a method name of ``rllabel eval`` that acts per decision)."""

    metadata = {"render_modes": []}

    def __init__(self, dataset="nba", split: str = "train", scene: int | None = None, others: str = "no", config=None):
        from rllabel.evaluation.harness import make_policy

        self.multi = LabelPlacementParallelEnv(dataset, split, scene, config)
        self.others = make_policy(others, self.multi.config, self.multi.dataset, None, self.multi.dataset.scenes)
        if getattr(self.others, "output", "action") != "action":
            raise RLLabelError(f"method {others!r} acts every physics step; the other labels need a per-decision method "
                               "(no, force, authors, rl)")
        self.observation_space = self.multi.observation_space(None)
        self.action_space = self.multi.action_space(None)
        self.agent: str | None = None

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        obs, infos = self.multi.reset(seed=seed)
        self.others.reset(1, self.multi.world.num_slots)
        if hasattr(self.others, "bind"):
            self.others.bind(self.multi.world)
        self.agent = self.multi.agents[int(self.np_random.integers(len(self.multi.agents)))]
        return obs[self.agent], {"agent": self.agent}

    def step(self, action):
        world = self.multi.world
        rest = np.asarray(self.others(world.obs, world.view()), float)
        actions = {a: rest[0, self.multi._slot_of[a]] for a in self.multi.agents}
        actions[self.agent] = action
        obs, rew, term, trunc, info = self.multi.step(actions)
        done_here = term.get(self.agent, False) or trunc.get(self.agent, False)
        out = obs.get(self.agent, {k: np.zeros(s.shape, np.float32) for k, s in self.observation_space.spaces.items()})
        return out, rew.get(self.agent, 0.0), bool(term.get(self.agent, False)), bool(trunc.get(self.agent, False)), \
            {**info.get(self.agent, {}), "agent": self.agent, "episode_over": done_here}
