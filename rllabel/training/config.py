"""Typed training configuration (PPO and curriculum), separate from the environment's configuration.

Defaults follow the authors' ML-Agents settings where they carry over (REFERENCE.md): learning rate 3e-4
with linear decay, clip 0.2, GAE lambda 0.95, gamma 0.995, 3 epochs, minibatch 1024, entropy 0.002 (NBA) /
0.001 (STU), horizon 256 (NBA) / 128 (STU), and the curriculum on the number of controlled labels.
The buffer is smaller than the authors' 204,800 agent-steps so that a CPU iteration stays short; what a
CPU budget needs is documented in the README beside the measured ablations.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from rllabel.models.policy import ModelConfig


@dataclass(frozen=True)
class TrainConfig:
    """Everything ``rllabel train`` needs besides the data set."""

    total_steps: int = 4_000_000
    """Agent-decisions to train for (one label's decision = one step, as ML-Agents counts)."""
    num_envs: int = 64
    """Scenes collected side by side."""
    horizon: int = 64
    """Decisions per environment per collection (the authors' time horizon is 256 NBA / 128 STU)."""
    epochs: int = 3
    minibatch: int = 2048
    """Agent-steps per gradient step."""
    lr: float = 3e-4
    lr_decay: bool = True
    """Linear decay to zero over training."""
    clip: float = 0.2
    gamma: float = 0.995
    lmbda: float = 0.95
    entropy: float = 0.002
    value_coef: float = 0.5
    max_grad_norm: float = 1.0
    reward_scale: float = 1.0
    """Rewards are multiplied by this before learning (normalising the terms' magnitude)."""
    curriculum: tuple[tuple[float, int], ...] = ((0.0, 3), (0.2, 5), (0.4, 7), (0.6, 10))
    """(fraction of training, labels controlled per scene) steps; the rest stay above their objects."""
    warm_start_steps: int = 0
    """Behaviour-cloning updates on the tuned force baseline's actions before PPO (0 = off)."""
    warm_start_log_std: float = -1.5
    """Policy log standard deviation (before tanh) when PPO starts from the imitated policy."""
    eval_every: int = 5
    """Iterations between validation evaluations (full validation scenes, deterministic actions)."""
    residual: bool = False
    """Train the residual variant: actions correct the tuned force baseline (see LabelEnvConfig.residual_force)."""
    offset_path_penalty: float = 0.0
    """rllabel's DIST-pricing reward term per metre of label motion relative to its object (0 = the paper's
    reward; see RewardConfig.offset_path_penalty)."""
    critic_lookahead: tuple[float, ...] = ()
    """Asymmetric critic: seconds ahead at which the critic also sees the objects' recorded positions
    (() = the paper's critic, which sees what the actor sees)."""
    counterfactual_horizon: int = 0
    """rllabel's per-label advantage (residual only; 0 = PPO's GAE): each label's action is scored by the
    exact gain in team return of replaying it alone against the force baseline's action for this many
    decisions of the recording (LabelEnvConfig.counterfactual_horizon); the critic still learns GAE targets."""
    residual_dead_band: float = 0.0
    """Residual variant: corrections shorter than this count as zero (see LabelEnvConfig.residual_dead_band)."""
    augment: tuple[str, ...] = ()
    """rllabel's training-scene augmentation (() = the paper's 16 train scenes): 'mirror' and/or 'reverse'
    add the mirror images and the time-reversed copies of the train scenes (``rllabel.data.augment``)."""
    teacher_passes: int = 0
    """rllabel's distillation (residual only; 0 = off): DAgger passes of the look-ahead teacher
    (``rllabel.training.teacher``) before PPO; the actor is regressed on the teacher's corrections."""
    teacher_prediction: str = "constant-velocity"
    """How the teacher predicts the objects: 'constant-velocity' (what an AR system knows) or 'recorded'
    (the recording's future, a privileged teacher)."""
    teacher_horizon: int = 6
    """Decisions the teacher simulates ahead per candidate."""
    teacher_updates: int = 1000
    """Regression updates (batch 1024) on all the data so far after each teacher pass."""
    seed: int = 0
    model: ModelConfig = field(default_factory=ModelConfig)
    yaw_range: tuple[float, float] = (0.0, 0.0)
    """Viewpoint randomisation during training (degrees of head yaw)."""
    pitch_range: tuple[float, float] = (45.0, 45.0)
    threads: int = 2
    """torch intra-op threads."""
    workers: int = 1
    """Collector processes (TorchRL MultiSyncCollector when > 1; needs a fixed number of controlled labels)."""


def train_config(dataset: str, preset: str = "faithful", **overrides) -> TrainConfig:
    """Defaults per data set; ``paper-text`` uses the paper's curriculum (NBA 2 -> 10 in steps of 2)."""
    stu = dataset == "stu"
    cfg = TrainConfig(
        entropy=0.001 if stu else 0.002,
        curriculum=((0.0, 4), (0.25, 8), (0.4, 12), (0.5, 16), (0.6, 20)) if stu else ((0.0, 3), (0.2, 5), (0.4, 7), (0.6, 10)),
    )
    if preset == "paper-text":
        cfg = replace(cfg, curriculum=((0.0, 4), (0.2, 8), (0.4, 12), (0.6, 16), (0.8, 20)) if stu
                      else ((0.0, 2), (0.2, 4), (0.4, 6), (0.6, 8), (0.8, 10)))
    return replace(cfg, **overrides) if overrides else cfg


def controlled_at(cfg: TrainConfig, fraction: float) -> int:
    """Labels controlled per scene at ``fraction`` of training (a pure function of the config)."""
    n = cfg.curriculum[0][1]
    for start, count in cfg.curriculum:
        if fraction >= start:
            n = count
    return n
