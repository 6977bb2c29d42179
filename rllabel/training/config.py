"""Typed training configuration (PPO and curriculum), separate from the environment's configuration.

The defaults are the recipe the authors' trainer ran (their ML-Agents PPO, ``C_NBA.yaml`` / ``C_STU.yaml``
and its ``optimizer_torch.py``): a buffer of 204,800 agent-steps updated for 3 epochs in minibatches of
1024; learning rate 3e-4, clip epsilon 0.2 -> 0.1 and entropy beta 0.002 (NBA) / 0.001 (STU) -> 1e-5, all
decaying linearly over the run's total steps; GAE lambda 0.95, gamma 0.995; time horizon 256 (NBA) / 128
(STU); PPO's ratio clipped per action component; a clipped squared-error value loss with weight 0.5; no
gradient-norm clipping; the curriculum on the number of controlled labels by training progress; no
behaviour-cloning warm start. ``LEGACY_PPO`` holds the settings rllabel trained with before (kept to measure
what the recipe changes), ``RLLABEL_PPO`` rllabel's measured improvements beside the recipe.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from rllabel.models.policy import ModelConfig


@dataclass(frozen=True)
class TrainConfig:
    """Everything ``rllabel train`` needs besides the data set."""

    total_steps: int = 4_000_000
    """Agent-decisions to train for (one label's decision = one step, as ML-Agents counts); every schedule
    decays over this many steps."""
    num_envs: int = 32
    """Scenes collected side by side."""
    horizon: int = 256
    """Decisions per environment per collection (the authors' time horizon: 256 NBA, 128 STU)."""
    buffer_size: int = 204_800
    """Agent-steps gathered (over as many collections as it takes) before each PPO update (ML-Agents'
    buffer_size); 0 = update after every collection."""
    epochs: int = 3
    minibatch: int = 1024
    """Agent-steps per gradient step."""
    lr: float = 3e-4
    lr_decay: bool = True
    """Linear decay to zero over training."""
    clip: float = 0.2
    clip_final: float = 0.1
    """Clip epsilon at the end of training (linear decay from ``clip``; equal to ``clip`` = constant)."""
    gamma: float = 0.995
    lmbda: float = 0.95
    entropy: float = 0.002
    """Entropy weight (ML-Agents' beta, which weighs the entropy averaged over the action's components)."""
    entropy_final: float | None = 1e-5
    """Entropy weight at the end of training (linear decay from ``entropy``)."""
    value_coef: float = 0.5
    value_loss: str = "l2"
    """Critic loss: 'l2' (squared error, ML-Agents) or 'smooth_l1'."""
    clip_value: bool = True
    """Clip the value prediction's change to the current clip epsilon around the collected value and take the
    worse of the two losses (ML-Agents' trust-region value loss)."""
    ratio: str = "per-component"
    """PPO's probability ratio: 'per-component' (one ratio per action component, each clipped, the losses
    summed: ML-Agents' ``trust_region_policy_loss``) or 'joint' (of the whole action: TorchRL's default, and
    what rllabel's runs before this field used)."""
    max_grad_norm: float = 0.0
    """Gradient-norm clipping (0 = none, as ML-Agents)."""
    reward_scale: float = 1.0
    """Rewards are multiplied by this before learning (normalising the terms' magnitude)."""
    curriculum: tuple[tuple[float, int], ...] = ((0.0, 3), (0.2, 5), (0.4, 7), (0.6, 10))
    """(fraction of training, labels controlled per scene) steps; the rest stay above their objects."""
    warm_start_steps: int = 0
    """Behaviour-cloning updates on the tuned force baseline's actions before PPO (0 = off)."""
    initial_offset: float = 0.0
    """rllabel's exploring starts for the training scenes (0 = the paper's; see LabelEnvConfig.initial_offset);
    validation and scoring always start above the objects."""
    init_from: str = ""
    """A policy checkpoint (``best.pt``) whose actor, and critic where it has one, PPO starts from instead of
    fresh weights ("" = fresh, the recipe). Its sizes must match ``model``; an ablation, not the recipe."""
    warm_start_log_std: float = -1.5
    """Policy log standard deviation (before tanh) when PPO starts from the imitated policy."""
    eval_every: int = 1
    """Updates between evaluations (the validation scenes, and the faithful reward on the train scenes; both
    deterministic, every label controlled)."""
    residual: bool = False
    """Train the residual variant: actions correct the tuned force baseline (see LabelEnvConfig.residual_force)."""
    offset_path_penalty: float = 0.0
    """rllabel's DIST-pricing reward term per metre of label motion relative to its object (0 = the paper's
    reward; see RewardConfig.offset_path_penalty)."""
    label_path_penalty: float = 0.0
    """rllabel's reward term pricing the DIST metric itself: per metre the label's path exceeds its object's
    (0 = the paper's reward; see RewardConfig.label_path_penalty)."""
    crossing_weight: float = 1.0
    """rllabel's reward variant (1 = the paper's reward): the crossing penalty is multiplied by this in
    training, so that pricing DIST is not paid for in crossings (validation is scored with the paper's)."""
    offset_path_penalty_from: int = 0
    """The agent-decision from which the late reward variants (``offset_path_penalty``, ``label_path_penalty``,
    ``crossing_weight``) apply (0 = the whole run): switched on after PPO has learnt to avoid occlusions and
    crossings without them. A resumed run may add them from its checkpoint's step on (``rllabel train
    --resume DIR --label-path-penalty W --path-penalty-from STEP``)."""
    occlusion_weight: float = 1.0
    """rllabel's reward variant (1 = the paper's reward): the occlusion penalty is multiplied by this in
    training, which moves PPO's trade-off from crossings towards occlusions (validation and the faithful
    reward per label-decision are always scored with the paper's reward)."""
    overlap_feature: bool = False
    """rllabel's observation option (off = the authors' observation): every neighbour also carries the signed
    share of the label's panel it overlaps on screen (``ObservationConfig.overlap``); the policy keeps it in
    evaluation, export and the runtime."""
    residual_dead_band: float = 0.0
    """Residual variant: corrections shorter than this count as zero (see LabelEnvConfig.residual_dead_band)."""
    augment: tuple[str, ...] = ()
    """rllabel's training-scene augmentation (() = the paper's 16 train scenes): 'mirror' and/or 'reverse'
    add the mirror images and the time-reversed copies of the train scenes (``rllabel.data.augment``)."""
    extra_train: str = ""
    """rllabel's extra train scenes ('' = the paper's train split): 'nba-quarter' adds the windows of the NBA
    quarter that no paper scene uses (``rllabel.data.augment.nba_quarter_scenes``), 'stu-uni' the windows of
    uni_examples outside STU scene 25 (``stu_uni_scenes``); augmented like the rest."""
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
    seed: int = 0
    model: ModelConfig = field(default_factory=ModelConfig)
    yaw_range: tuple[float, float] = (0.0, 0.0)
    """Viewpoint randomisation during training (degrees of head yaw)."""
    pitch_range: tuple[float, float] = (45.0, 45.0)
    threads: int = 2
    """torch intra-op threads."""
    workers: int = 1
    """Collector processes (TorchRL MultiSyncCollector when > 1; needs a fixed number of controlled labels)."""

    def to_dict(self) -> dict:
        """JSON-ready settings, stored in every run folder and checkpoint."""
        from dataclasses import asdict

        from rllabel._util import plain

        return plain(asdict(self))

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        """The configuration :meth:`to_dict` wrote (older runs get the settings they ran with)."""
        return config_from_dict(d)


LEGACY_PPO = dict(
    num_envs=64, horizon=64, buffer_size=0, minibatch=2048, clip_final=0.2, entropy_final=None, value_loss="smooth_l1",
    clip_value=False, max_grad_norm=1.0, eval_every=5, ratio="joint",
    model=ModelConfig(init_log_std=-0.5, activation="relu", head="tanh-normal"),
)
"""rllabel's PPO settings before the authors' recipe: a TanhNormal head at log-std -0.5 with ReLU, short
horizon, an update after every 4k-decision collection, smooth-L1 value loss, gradient clipping at 1, constant
epsilon and entropy weight (``entropy_final`` None = constant)."""
RLLABEL_PPO = dict(
    gamma=0.9, minibatch=256, buffer_size=20_480, clip_value=False, curriculum=((0.0, 10 ** 6),),
    model=ModelConfig(embed=32, hidden=64, input_norm=True), augment=("mirror", "reverse"),
)
"""rllabel's settings beside the authors' recipe (``--recipe rllabel``; docs/experiments.md, 'PPO recipe'): every
label controlled from the start, inputs standardised, a 1 s discount horizon (gamma 0.9 against 0.995), four
times the gradient steps per sample (minibatches of 256), an update every collection (buffer 20,480) without
value clipping, the 32/64 network (as good as 128/256 per step, 3.7x cheaper), and the train scenes' mirror
images and time-reversed copies (4x the scenes). Measured on NBA at 1.56M steps: train-scene reward -0.014
against -0.027 (the recipe with the same network, inputs and no curriculum); the augmentation then lowered the
validation objective at 2.95M steps from 0.181 to 0.151 (measured 2026-12-17), where the 16 train scenes alone had
begun to be learnt by heart."""
RECIPE_SETTINGS = {"mlagents": {}, "legacy": LEGACY_PPO, "rllabel": RLLABEL_PPO}
"""What each ``--recipe`` changes in the authors' recipe (the dataclass defaults)."""
RECIPES = tuple(RECIPE_SETTINGS)


def train_config(dataset: str, preset: str = "faithful", recipe: str = "mlagents", **overrides) -> TrainConfig:
    """Defaults per data set; ``paper-text`` uses the paper's curriculum (NBA 2 -> 10 in steps of 2);
    ``recipe='legacy'`` applies :data:`LEGACY_PPO`, ``recipe='rllabel'`` :data:`RLLABEL_PPO`."""
    from rllabel.errors import RLLabelError

    if recipe not in RECIPES:
        raise RLLabelError(f"unknown training recipe {recipe!r}; expected one of {', '.join(RECIPES)}")
    stu = dataset == "stu"
    cfg = TrainConfig(
        entropy=0.001 if stu else 0.002,
        horizon=128 if stu else 256,
        curriculum=((0.0, 4), (0.25, 8), (0.4, 12), (0.5, 16), (0.6, 20)) if stu else ((0.0, 3), (0.2, 5), (0.4, 7), (0.6, 10)),
    )
    cfg = replace(cfg, **RECIPE_SETTINGS[recipe])
    if preset == "paper-text":
        cfg = replace(cfg, curriculum=((0.0, 4), (0.2, 8), (0.4, 12), (0.6, 16), (0.8, 20)) if stu
                      else ((0.0, 2), (0.2, 4), (0.4, 6), (0.6, 8), (0.8, 10)))
    return replace(cfg, **overrides) if overrides else cfg


def config_from_dict(t: dict) -> TrainConfig:
    """A :class:`TrainConfig` from a run's ``config.json`` ``train`` entry; a run recorded before a field existed
    gets the value it actually ran with (:data:`LEGACY_PPO` for the PPO settings, older model defaults)."""
    t = dict(t)
    legacy = "buffer_size" not in t
    known = set(TrainConfig.__dataclass_fields__)
    if legacy:
        for k, v in LEGACY_PPO.items():
            if k != "model" and k not in t:
                t[k] = v
    t.setdefault("ratio", "joint")  # runs recorded before the field existed used the joint ratio
    t["model"] = ModelConfig.from_dict(t.get("model", {}))
    for k in ("curriculum",):
        if k in t:
            t[k] = tuple(tuple(c) for c in t[k])
    for k in ("yaw_range", "pitch_range", "augment"):
        if k in t:
            t[k] = tuple(t[k])
    return TrainConfig(**{k: v for k, v in t.items() if k in known})


def linear(start: float, end: float | None, fraction: float) -> float:
    """ML-Agents' linear schedule: ``start`` at the beginning, ``end`` at the end (None = constant)."""
    if end is None:
        return start
    f = min(max(fraction, 0.0), 1.0)
    return (start - end) * (1.0 - f) + end


def schedules(cfg: TrainConfig, fraction: float) -> dict:
    """Learning rate, clip epsilon and entropy weight at ``fraction`` of training."""
    return {"lr": linear(cfg.lr, 1e-10 if cfg.lr_decay else cfg.lr, fraction),
            "clip": linear(cfg.clip, cfg.clip_final, fraction),
            "entropy": linear(cfg.entropy, cfg.entropy_final, fraction)}


def controlled_at(cfg: TrainConfig, fraction: float) -> int:
    """Labels controlled per scene at ``fraction`` of training (a pure function of the config)."""
    n = cfg.curriculum[0][1]
    for start, count in cfg.curriculum:
        if fraction >= start:
            n = count
    return n
