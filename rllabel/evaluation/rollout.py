"""Play a placement method on recorded scenes and keep every physics step.

All scenes of a split run side by side in one :class:`LabelWorld` batch (one environment per scene), so an
evaluation costs one batched MuJoCo rollout and one geometry pass per decision whatever the split's size.
The recording is what the metrics, the report and the viewer read; nothing is re-simulated later.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rllabel.envs.factory import make_world  # noqa: F401 - its home is the task; imported from here before
from rllabel.envs.rollout import Step, rollout
from rllabel.envs.world import LabelWorld


@dataclass
class Recording:
    """Per-physics-step arrays of B scenes: [B, T, M, ...] (T = physics steps of the longest scene)."""

    object_pos: np.ndarray
    present: np.ndarray
    offsets: np.ndarray
    rel_vel: np.ndarray
    occupant: np.ndarray
    """[B, T, M] index of the scene object held by each slot (-1 = empty)."""
    steps: np.ndarray
    """[B] physics steps recorded for each scene."""
    cam_pos: np.ndarray
    cam_rot: np.ndarray
    observations: dict = field(default_factory=dict)
    """Per decision, for learned methods: 'own' [B, D, M, F], 'neighbours', 'neighbour_mask', 'agent_mask'."""


def record(world: LabelWorld, policy, keep_observations: bool = False) -> Recording:
    """Run ``policy`` on every environment of ``world`` (env i plays scene i) from start to end."""
    b = world.num_envs
    cols = {k: [] for k in ("object_pos", "present", "offsets", "rel_vel", "occupant")}
    obs_log = {k: [] for k in ("own", "neighbours", "neighbour_mask", "agent_mask")} if keep_observations else {}

    def keep(world, step: Step) -> None:
        if keep_observations and step.obs is not None:
            obs = step.obs
            obs_log["own"].append(obs.self_features.astype(np.float32))
            obs_log["neighbours"].append(obs.neighbours.astype(np.float32))
            obs_log["neighbour_mask"].append(obs.neighbour_mask.copy())
            obs_log["agent_mask"].append(obs.agent_mask.copy())
        _append(cols, world, step.physics_steps)

    rollout(world, policy, [keep], scene_ids=np.arange(b))
    total = world.bank.num_decisions[world.scene_of] * world.config.physics_steps_per_decision
    arrays = {key: np.concatenate(v, axis=1) for key, v in cols.items()}
    # Scenes shorter than the longest keep their samples up to their own end only.
    t = np.arange(arrays["present"].shape[1])
    arrays["present"] &= (t[None] < total[:, None])[..., None]
    return Recording(
        **arrays, steps=total, cam_pos=world.camera.pos.copy(), cam_rot=world.camera.rot.copy(),
        observations={key: np.stack(v, 1) for key, v in obs_log.items()} if keep_observations else {},
    )


def _append(cols, world: LabelWorld, n: int) -> None:
    s = world.last
    cols["object_pos"].append(s.object_pos)
    cols["present"].append(s.present)
    cols["offsets"].append(s.offsets)
    cols["rel_vel"].append(s.rel_vel)
    ks = np.minimum(world.k[:, None] - n + 1 + np.arange(n), world.bank.occupant.shape[1] - 1)
    cols["occupant"].append(world.bank.occupant[world.scene_of[:, None], ks])
