"""Fast in-loop metrics: OCC, INT and DIST of a whole batch, accumulated while the policy runs.

Used where thousands of episodes must be scored cheaply (tuning the force weights, validating checkpoints
during training). The numbers are the primary definitions (same rays, same samples) as
the full harness computes them; the full harness adds the other readings and extra metrics.
"""

from __future__ import annotations

import numpy as np

from rllabel.envs.rollout import Step, rollout
from rllabel.envs.world import LabelWorld
from rllabel.geometry.metrics import path_steps
from rllabel.geometry.occlusion import distinct_count


def run_quick(world: LabelWorld, policy, scene_ids: np.ndarray) -> dict:
    """Play ``policy`` on ``scene_ids`` (one per environment); per-environment OCC, INT, DIST_m arrays, and
    the reward the world's configuration gives over the controlled label-decisions."""
    b, m = world.num_envs, world.num_slots
    occ = np.zeros(b); cross = np.zeros(b); frames = np.zeros(b)
    reward = np.zeros(b); decisions = np.zeros(b)
    lab_path = np.zeros((b, m)); obj_path = np.zeros((b, m)); seen = np.zeros((b, m), bool)
    prev_lab = prev_obj = prev_pres = None

    def accumulate(world, step: Step) -> None:
        nonlocal prev_lab, prev_obj, prev_pres
        if step.result is not None:  # scenes that ended earlier in the batch keep stepping: they do not count
            live = step.result.controlled & step.live[:, None]
            reward[:] += (step.result.reward * live).sum(1)
            decisions[:] += live.sum(1)
        s = world.last
        pres = s.present  # [B, S, M]
        bs, ss = pres.shape[:2]
        hits = s.first_hit.reshape(bs * ss, m, -1)
        occ[:] += (distinct_count(hits).reshape(bs, ss, m) * pres).sum((1, 2))
        cross[:] += (s.crossings * pres).sum((1, 2))
        frames[:] += pres.sum((1, 2))
        lab = s.label_pos[..., :2]
        obj = s.object_pos
        if prev_lab is not None:
            lab = np.concatenate([prev_lab[:, None], lab], 1)
            obj = np.concatenate([prev_obj[:, None], obj], 1)
            pres = np.concatenate([prev_pres[:, None], pres], 1)
        lab_step, obj_step = path_steps(lab, obj, pres, axis=1)
        lab_path[:] += lab_step.sum(1)
        obj_path[:] += obj_step.sum(1)
        seen[:] |= s.present.any(1)
        prev_lab, prev_obj, prev_pres = s.label_pos[:, -1, :, :2], s.object_pos[:, -1], s.present[:, -1]

    rollout(world, policy, [accumulate], scene_ids=scene_ids)
    extra = np.where(seen, lab_path - obj_path, 0.0)
    labels = np.maximum(seen.sum(1), 1)
    return {
        "OCC": occ / np.maximum(frames, 1), "INT": cross / np.maximum(frames, 1),
        "DIST_m": extra.sum(1) / labels, "label_frames": frames, "labels": seen.sum(1),
        "extra_m": extra.sum(1),
        # The task's reward summed over each scene's controlled label-decisions (policies that act every
        # physics step get none), and how many such decisions there were.
        "reward": reward, "decisions": decisions,
    }
