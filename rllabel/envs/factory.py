"""Building a :class:`LabelWorld` from recorded scenes: what training, evaluation and the viewer all start from.

It lives with the task rather than with the evaluation harness because training, the force tuning and the
experiments build worlds too, and none of them should have to import the harness to do so.
"""

from __future__ import annotations

from rllabel.envs.config import LabelEnvConfig
from rllabel.envs.scene_bank import make_bank
from rllabel.envs.world import LabelWorld


def make_world(scenes, kind: str, config: LabelEnvConfig, seed: int = 0, num_slots: int | None = None) -> LabelWorld:
    """One environment per scene of ``scenes`` (env i plays scene i), on ``kind``'s MuJoCo scene ('court' or
    'campus'); ``num_slots`` pads to a given slot count (e.g. to copy state between two worlds)."""
    lay = config.layout
    bank = make_bank(scenes, lay.physics_dt, config.physics_steps_per_decision, config.physics_steps_per_row,
                     config.interpolate_objects, num_slots)
    return LabelWorld(bank, kind, config, num_envs=len(scenes), seed=seed)
