"""Helpers of the runtime tests (imported by conftest.py and the test modules)."""

from __future__ import annotations

import numpy as np
import torch

from rllabel.models.policy import ModelConfig, make_actor, policy_state

DIMS = (54, 13, 2)
TINY = ModelConfig(embed=16, hidden=32)

def tiny_actor(seed: int = 0, gain: float = 100.0):
    torch.manual_seed(seed)
    actor = make_actor(*DIMS, TINY)
    actor.module[0].module.loc.weight.data.mul_(gain)
    return actor.eval()

def save_checkpoint(path, actor, cfg=TINY, dataset="nba"):
    torch.save(policy_state(actor, DIMS, cfg, dataset), path)
    return path

def replay(placer, world, rec, hz: float | None = None):
    """Feed a recorded scene to ``placer`` and return the largest |offset - env offset| (metres).

    ``hz=None`` feeds one frame per physics step (what a recording holds). Otherwise frames arrive at ``hz``
    with the objects as the environment holds them (each physics sample until the next one), and the
    reference is the environment's offsets interpolated linearly to the frame's time.
    """
    bank, b = world.bank, 0
    steps = int(rec.steps[b])
    # Environment offsets at physics sample k (sample 0: every label starts above its object).
    env_off = np.concatenate([np.zeros((1,) + rec.offsets.shape[2:]), rec.offsets[b, :steps]])
    cam = (world.camera.pos[b], world.camera.rot[b])
    dt_phys = world.config.layout.physics_dt
    times = np.arange(steps + 1) * dt_phys if hz is None else np.arange(int(steps * dt_phys * hz) + 1) / hz
    worst, prev_t = 0.0, 0.0
    for f, t in enumerate(times):
        k = min(int(np.floor(t / dt_phys + 1e-9)), steps)
        slots = np.flatnonzero(bank.occupant[b, k] >= 0)
        out = placer.update(bank.occupant[b, k, slots], bank.positions[b, k, slots], bank.velocities[b, k, slots],
                            cam, dt=(1 / hz if hz else dt_phys))
        a = t / dt_phys - k
        ref = env_off[k, slots] + a * (env_off[min(k + 1, steps), slots] - env_off[k, slots])
        if slots.size:
            worst = max(worst, float(np.abs(out.offsets - ref).max()))
    return worst
