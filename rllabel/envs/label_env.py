"""The TorchRL environment: a thin tensordict wrapper around :class:`~rllabel.envs.world.LabelWorld`.

Layout of a step's tensordict (``B`` scenes, ``M`` agent slots, ``K`` neighbours):

* ``("agents", "observation", "own")`` [B, M, 54] (the label's own stacked state),
  ``("agents", "observation", "neighbours")`` [B, M, K, 13] (14 with ``ObservationConfig.overlap``),
  ``("agents", "observation", "neighbour_mask")`` [B, M, K];
* ``("agents", "mask")`` [B, M]: the slot holds a present, policy-controlled label. Padded or absent
  slots and labels outside the curriculum's count are False: their reward is 0 and their action ignored;
* ``("agents", "action")`` [B, M, 2]: in [-1, 1], or with ``action_clip`` c > 1 any real x, which the
  simulation receives as clip(x, -c, c) / c (the authors' Gaussian head: c = 3);
* ``("agents", "reward")`` [B, M, 1] and its terms ``("agents", "reward_terms", "occlusion" | "crossing" |
  "movement")``, which sum to it; ``("agents", "info", "occlusions" | "crossings")`` count events;
* ``done`` / ``terminated`` / ``truncated`` [B, 1]: episodes end by truncation when the recording ends.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from rllabel.data.trajectories import Trajectories
from rllabel.envs.config import LabelEnvConfig
from rllabel.envs.observations import observed_neighbour_dim
from rllabel.envs.scene_bank import make_bank
from rllabel.envs.world import LabelWorld, Observation, StepResult

REWARD_TERMS = ("occlusion", "crossing", "movement")


def _t(x: np.ndarray, dtype=torch.float32) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(x)).to(dtype)


class LabelPlacementEnv(EnvBase):
    """Batched multi-agent label placement over recorded scenes, stepped by MuJoCo."""

    def __init__(self, scenes: list[Trajectories], kind: str, config: LabelEnvConfig, num_envs: int = 16,
                 seed: int = 0, scene_pool=None, num_slots: int | None = None, device: str = "cpu",
                 action_clip: float = 1.0):
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.action_clip = float(action_clip)
        lay = config.layout
        bank = make_bank(scenes, lay.physics_dt, config.physics_steps_per_decision, config.physics_steps_per_row,
                         config.interpolate_objects, num_slots)
        self.config = config
        self.world = LabelWorld(bank, kind, config, num_envs, seed=seed)
        self.scene_pool = None if scene_pool is None else np.asarray(scene_pool)
        self.num_slots = bank.num_slots
        b, m, k = num_envs, self.num_slots, config.observation.num_neighbours
        agent_shape = (b, m)
        obs_specs = {
            "own": Unbounded(shape=(b, m, self.world.own_dim)),
            "neighbours": Unbounded(shape=(b, m, k, observed_neighbour_dim(config.observation))),
            "neighbour_mask": Binary(shape=(b, m, k), dtype=torch.bool),
        }
        self.observation_spec = Composite(
            agents=Composite(
                observation=Composite(obs_specs, shape=agent_shape),
                mask=Binary(shape=(b, m), dtype=torch.bool),
                reward_terms=Composite({t: Unbounded(shape=(b, m, 1)) for t in REWARD_TERMS}, shape=agent_shape),
                info=Composite(
                    occlusions=Unbounded(shape=(b, m, 1)), crossings=Unbounded(shape=(b, m, 1)), shape=agent_shape
                ),
                shape=agent_shape,
            ),
            shape=(b,),
        )
        self.action_spec = Composite(
            agents=Composite(action=(Bounded(-1.0, 1.0, shape=(b, m, 2)) if self.action_clip == 1.0
                                     else Unbounded(shape=(b, m, 2))), shape=agent_shape), shape=(b,)
        )
        self.reward_spec = Composite(agents=Composite(reward=Unbounded(shape=(b, m, 1)), shape=agent_shape), shape=(b,))
        self.done_spec = Composite(
            done=Binary(shape=(b, 1), dtype=torch.bool),
            terminated=Binary(shape=(b, 1), dtype=torch.bool),
            truncated=Binary(shape=(b, 1), dtype=torch.bool),
            shape=(b,),
        )
        self._set_seed(seed)

    # --- TorchRL hooks ------------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None):
        self.world.seed(0 if seed is None else int(seed))
        return seed

    def _reset(self, tensordict: TensorDict | None = None, **kwargs) -> TensorDict:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None:
            env_ids = np.arange(self.batch_size[0])
        else:
            env_ids = np.nonzero(mask.reshape(-1).cpu().numpy())[0]
        obs = self.world.reset(env_ids, pool=self.scene_pool)
        zeros = np.zeros(obs.agent_mask.shape)
        td = self._pack(obs, None, zeros)
        done = torch.zeros(self.batch_size[0], 1, dtype=torch.bool)
        td.update({"done": done, "terminated": done.clone(), "truncated": done.clone()})
        return td

    def _step(self, tensordict: TensorDict) -> TensorDict:
        action = tensordict.get(("agents", "action")).detach().cpu().numpy()
        if self.action_clip != 1.0:
            action = np.clip(action, -self.action_clip, self.action_clip) / self.action_clip
        result = self.world.step(action)
        td = self._pack(self.world.obs, result, None)
        done = torch.from_numpy(result.done.reshape(-1, 1).copy())
        td.update({"done": done, "terminated": torch.zeros_like(done), "truncated": done.clone()})
        return td

    def _pack(self, obs: Observation, result: StepResult | None, zeros) -> TensorDict:
        b, m = obs.agent_mask.shape
        if result is None:
            terms = {t: zeros for t in REWARD_TERMS}
            info = {"occlusions": zeros, "crossings": zeros}
            reward = zeros
        else:
            terms = {"occlusion": result.reward_occlusion, "crossing": result.reward_crossing,
                     "movement": result.reward_movement}
            info = {"occlusions": result.occlusions, "crossings": result.crossings}
            reward = result.reward
        agents = {
            "observation": {
                "own": _t(obs.self_features),
                "neighbours": _t(obs.neighbours),
                "neighbour_mask": torch.from_numpy(obs.neighbour_mask.copy()),
            },
            "mask": torch.from_numpy(obs.agent_mask.copy()),
            "reward_terms": {k: _t(v[..., None]) for k, v in terms.items()},
            "info": {k: _t(v[..., None]) for k, v in info.items()},
        }
        if result is not None:
            agents["reward"] = _t(reward[..., None])
        td = TensorDict({"agents": TensorDict(agents, batch_size=[b, m])}, batch_size=[b])
        return td
