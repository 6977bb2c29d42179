"""The settings of rllabel's research variants, one block of a training configuration.

These variants (the residual policy, its dead band, the look-ahead teacher's distillation) are measured beside
the recipe, not part of it: the shipped recipes leave every one of them off, and what they change is reported in
docs/experiments.md as an ablation. They are kept in their own block, :attr:`TrainConfig.experiment`
(``rllabel.training.config``), and a recipe file's ``[experiment]`` section, so that the core's training
configuration holds only the product's recipe, and ``rllabel train`` has no flags for them.

This module is plain data (no torch, no MuJoCo, nothing of the core): the core carries the block and stores it in
run folders and checkpoints without running any experiment. The variants themselves plug into the core when
:mod:`rllabel.experiments.register` is imported (the residual base policy is the baselines' own).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ExperimentConfig:
    """rllabel's research variants of a training run (all off by default: the recipe)."""

    residual: bool = False
    """Train the residual variant: actions correct the tuned force baseline (see LabelEnvConfig.residual_force)."""
    residual_dead_band: float = 0.0
    """Residual variant: corrections shorter than this count as zero (see LabelEnvConfig.residual_dead_band)."""
    teacher_passes: int = 0
    """rllabel's distillation (residual only; 0 = off): DAgger passes of the look-ahead teacher
    (``rllabel.experiments.lookahead``) before PPO; the actor is regressed on the teacher's corrections."""
    teacher_prediction: str = "constant-velocity"
    """How the teacher predicts the objects: 'constant-velocity' (what an AR system knows) or 'recorded'
    (the recording's future, a privileged teacher)."""
    teacher_horizon: int = 6
    """Decisions the teacher simulates ahead per candidate."""
    teacher_updates: int = 1000
    """Regression updates (batch 1024) on all the data so far after each teacher pass."""

    @classmethod
    def from_dict(cls, d: dict) -> "ExperimentConfig":
        """The block a run recorded (keys it does not know are ignored: a retired variant's)."""
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in dict(d).items() if k in known})


EXPERIMENT_FIELDS = tuple(ExperimentConfig.__dataclass_fields__)
"""The block's settings, which run folders and checkpoints written before the block existed store flat among the
training settings."""
