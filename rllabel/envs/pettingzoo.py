"""The label-placement task for other RL stacks: a PettingZoo ``ParallelEnv`` with one agent per label.

Each episode replays one recorded scene (a random scene of the split, or a fixed one). An agent is one
object's label for one stretch of presence: agents appear when their object enters the scene, are terminated
when it leaves, and are truncated together when the recording ends (named ``"<object id>"``, and
``"<object id>#2"`` ... should the same object return, since PettingZoo agents are never revived). The
dynamics, rewards and observations are :class:`~rllabel.envs.world.LabelWorld`'s, so numbers are comparable
with ``rllabel train`` and ``rllabel eval``.

    from rllabel.envs.pettingzoo import LabelPlacementParallelEnv
    env = LabelPlacementParallelEnv("nba")
    obs, infos = env.reset(seed=0)
    while env.agents:
        obs, rewards, terminated, truncated, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from rllabel.envs import config_for, split_indices
from rllabel.envs.observations import observed_neighbour_dim
from rllabel.errors import RLLabelError


def _appearances(bank, s: int, steps_per_decision: int) -> list[tuple[int, int, str, int]]:
    """(first decision, slot, agent name, last decision) of every stretch of presence in scene ``s`` of
    ``bank``, seen at the decisions' physics samples as the world observes them."""
    occ = bank.occupant[s][: bank.num_decisions[s] * steps_per_decision + 1: steps_per_decision]  # [D + 1, M]
    ids = bank.scenes[s].ids
    out, seen = [], {}
    for slot in range(occ.shape[1]):
        col = occ[:, slot]
        d = 0
        while d < len(col):
            obj = col[d]
            if obj < 0:
                d += 1
                continue
            start = d
            while d < len(col) and col[d] == obj:
                d += 1
            seen[obj] = seen.get(obj, 0) + 1
            out.append((start, slot, str(ids[obj]) if seen[obj] == 1 else f"{ids[obj]}#{seen[obj]}", d - 1))
    return sorted(out)


class LabelPlacementParallelEnv(ParallelEnv):
    """One recorded scene per episode, one agent per present label (PettingZoo parallel API)."""

    metadata = {"name": "rllabel_label_placement_v0", "render_modes": []}

    def __init__(self, dataset="nba", split: str = "train", scene: int | None = None, config=None):
        from rllabel.data import load_dataset
        from rllabel.envs.scene_bank import make_bank
        from rllabel.envs.world import LabelWorld

        ds = load_dataset(dataset) if isinstance(dataset, str) else dataset
        self.dataset = ds
        self.pool = split_indices(ds, split) if scene is None else [int(scene)]
        if not self.pool or not all(0 <= i < len(ds.scenes) for i in self.pool):
            raise RLLabelError(f"no such scenes in {ds.name}: {self.pool}")
        self.config = config or config_for(ds)
        cfg, lay = self.config, self.config.layout
        bank = make_bank([ds.scenes[i] for i in self.pool], lay.physics_dt, cfg.physics_steps_per_decision,
                         cfg.physics_steps_per_row, cfg.interpolate_objects)
        self.world = LabelWorld(bank, ds.kind, cfg, num_envs=1, seed=0, nthread=1)  # one scene of the pool at a time
        self._stretches = [_appearances(bank, s, cfg.physics_steps_per_decision) for s in range(len(self.pool))]
        names = {name for st in self._stretches for _, _, name, _ in st}
        self.possible_agents = sorted(names)
        self.agents: list[str] = []
        self._rng = np.random.default_rng(0)
        k = self.config.observation.num_neighbours
        self._obs_space = spaces.Dict({
            "own": spaces.Box(-np.inf, np.inf, (self.world.own_dim,), np.float32),
            "neighbours": spaces.Box(-np.inf, np.inf, (k, observed_neighbour_dim(self.config.observation)), np.float32),
            "neighbour_mask": spaces.Box(0.0, 1.0, (k,), np.float32),
        })
        self._act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._act_space

    # --- episode ---------------------------------------------------------------------------------------
    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self.world.seed(seed)
        self._scene = int(self._rng.integers(len(self.pool)))
        self.world.reset(scene_ids=[self._scene])
        self._slot_of: dict[str, int] = {}
        self._ends: dict[str, int] = {}
        self.agents = []
        self._arrive(0)
        return self._observations(), {a: {} for a in self.agents}

    def _arrive(self, decision: int) -> list[str]:
        new = []
        for start, slot, name, end in self._stretches[self._scene]:
            if start == decision:
                self._slot_of[name], self._ends[name] = slot, end
                self.agents.append(name)
                new.append(name)
        return new

    def _observations(self) -> dict:
        obs = self.world.obs
        out = {}
        for a in self.agents:
            j = self._slot_of[a]
            out[a] = {"own": obs.self_features[0, j].astype(np.float32),
                      "neighbours": obs.neighbours[0, j].astype(np.float32),
                      "neighbour_mask": obs.neighbour_mask[0, j].astype(np.float32)}
        return out

    def step(self, actions):
        m = self.world.num_slots
        a = np.zeros((1, m, 2))
        for name, act in actions.items():
            if name in self._slot_of and name in self.agents:
                a[0, self._slot_of[name]] = np.clip(np.nan_to_num(np.asarray(act, float)), -1.0, 1.0)
        res = self.world.step(a)
        decision = int(self.world.decision[0])
        done = bool(res.done[0])
        rewards, terminated, truncated, infos = {}, {}, {}, {}
        for name in list(self.agents):
            j = self._slot_of[name]
            rewards[name] = float(res.reward[0, j])
            infos[name] = {"occlusions": float(res.occlusions[0, j]), "crossings": float(res.crossings[0, j])}
            terminated[name] = self._ends[name] < decision and not done
            truncated[name] = done
        finished = {n for n in self.agents if terminated[n] or truncated[n]}
        self.agents = [n for n in self.agents if n not in finished]
        if not done:
            for name in self._arrive(decision):
                rewards[name], terminated[name], truncated[name], infos[name] = 0.0, False, False, {}
        obs = self._observations()
        return obs, rewards, terminated, truncated, infos

    def close(self):
        pass
