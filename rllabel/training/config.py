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

from rllabel.training.experiment import EXPERIMENT_FIELDS, ExperimentConfig
from rllabel.models.config import ModelConfig


@dataclass(frozen=True)
class Phase:
    """From a point of the run on, the training reward gains these terms (and the schedules a new length).

    A phase starts at the first update that reaches ``at_step`` agent-decisions (or ``at_fraction`` of
    ``total_steps``); its ``reward`` entries override the run's :attr:`TrainConfig.reward` from then on.
    ``schedule_steps`` (0 = unchanged) is the length the learning rate, clip and entropy schedules decay over
    from the phase on: a run trained to 4M steps and then trained on to 6M with a new reward term is one run
    of two phases, the first with schedules over 4M, the second over 6M.
    """

    at_step: int = 0
    at_fraction: float | None = None
    reward: dict = field(default_factory=dict)
    schedule_steps: int = 0

    def start(self, total_steps: int) -> int:
        """The agent-decision at which this phase begins."""
        if self.at_fraction is not None:
            return int(round(self.at_fraction * total_steps))
        return int(self.at_step)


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
    select_suite: str = ""
    """Checkpoint selection also on a suite's validation part ('' = the data set's validation scenes only, the
    paper's): e.g. 'unseen', whose ``part = "val"`` entries of the data set's kind (other head turns, ETH
    windows) join the validation scenes; the objective is the mean of theirs. Its test part is never read."""
    eval_every: int = 1
    """Updates between evaluations (the validation scenes, and the faithful reward on the train scenes; both
    deterministic, every label controlled)."""
    reward: dict = field(default_factory=dict)
    """The training reward's terms that differ from the data set's faithful reward: ``RewardConfig`` field ->
    value (e.g. ``{"offset_path_penalty": 0.1}``; {} = the paper's reward). The one home of every training
    reward setting: the environment reads them from here, validation and scoring always use the paper's
    reward (:data:`rllabel.envs.config.PAPER_REWARD` with the data set's movement term)."""
    phases: tuple = ()
    """:class:`Phase` entries: reward terms (and the schedules' length) that change from a step or a fraction
    of training on, e.g. DIST pricing switched on after PPO has learnt to avoid occlusions and crossings."""
    schedule_steps: int = 0
    """Steps over which the learning rate, clip epsilon and entropy weight decay (0 = ``total_steps``); a phase
    may set a new length from its start on."""
    overlap_feature: bool = False
    """rllabel's observation option (off = the authors' observation): every neighbour also carries the signed
    share of the label's panel it overlaps on screen (``ObservationConfig.overlap``); the policy keeps it in
    evaluation, export and the runtime."""
    crossing_feature: bool = False
    """rllabel's observation option (off = the authors' observation): every neighbour also carries 1 when it
    is a label whose leader line crosses the label's own on screen (``ObservationConfig.crossing``). A run
    that turns it on over an ``init_from`` policy trained without it starts from that policy exactly: the
    new input's weights start at zero (``ppo.widen_neighbour_inputs``)."""
    observation_frame: str = "view"
    """Whose rotation the policy's observation is measured in (``ObservationConfig.frame``): 'view' (the
    authors', the viewer's head) or 'aim' (level from the eye towards the scene: head turns change nothing the
    policy sees, so training under them teaches it nothing new). The policy keeps it in evaluation and export."""
    augment: tuple[str, ...] = ()
    """rllabel's training-scene augmentation (() = the paper's 16 train scenes): 'mirror' and/or 'reverse'
    add the mirror images and the time-reversed copies of the train scenes (``rllabel.data.augment``)."""
    extra_train: str = ""
    """rllabel's extra train scenes ('' = the paper's train split): 'nba-quarter' adds the windows of the NBA
    quarter that no paper scene uses (``rllabel.data.augment.nba_quarter_scenes``), 'stu-uni' the windows of
    uni_examples outside STU scene 25 (``stu_uni_scenes``); augmented like the rest."""
    procedural_scenes: int = 0
    """rllabel's procedural train scenes (0 = none, the paper's): this many scenes of the data set's kind drawn
    from :mod:`rllabel.data.procedural` (domain randomisation) and appended to the train split."""
    procedural_seed: int = 0
    """The seed of those scenes (the same seed, the same scenes)."""
    procedural: dict = field(default_factory=dict)
    """:class:`rllabel.data.procedural.ProceduralParams` values that differ from its defaults."""
    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)
    """rllabel's research variants (residual, dead band, look-ahead teacher; all off = the recipe), measured
    beside the recipe and kept apart from it (:mod:`rllabel.training.experiment`)."""
    seed: int = 0
    model: ModelConfig = field(default_factory=ModelConfig)
    yaw_range: tuple[float, float] = (0.0, 0.0)
    """Viewpoint randomisation during training (degrees of head yaw)."""
    pitch_range: tuple[float, float] = (45.0, 45.0)
    threads: int = 2
    """torch intra-op threads."""
    workers: int = 1
    """Collector processes (TorchRL MultiSyncCollector when > 1; needs a fixed number of controlled labels)."""
    device: str = "cpu"
    """Where the networks, the PPO loss and the optimizer run: 'cpu', 'cuda' or 'auto' (cuda when available).
    The environment and collection always run on the CPU; the collector gets one copy of the actor's weights
    per update."""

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


LEGACY_REWARD_FIELDS = ("offset_path_penalty", "label_path_penalty", "crossing_weight", "occlusion_weight",
                        "offset_path_penalty_from")
"""Flat reward settings of run folders and checkpoints written before :attr:`TrainConfig.reward` and phases
existed; :func:`reward_from_legacy` reads them back as what they meant."""
PAPER_PENALTY = 0.1
"""The paper's occlusion and crossing penalties, which the old weights multiplied."""


def reward_from_legacy(t: dict) -> tuple[dict, tuple]:
    """``(reward, phases)`` for the flat settings an older run recorded (weights, late DIST pricing)."""
    always, late = {}, {}
    if float(t.get("occlusion_weight", 1.0)) != 1.0:
        always["occlusion_penalty"] = PAPER_PENALTY * float(t["occlusion_weight"])
    if float(t.get("offset_path_penalty", 0.0)):
        late["offset_path_penalty"] = float(t["offset_path_penalty"])
    if float(t.get("label_path_penalty", 0.0)):
        late["label_path_penalty"] = float(t["label_path_penalty"])
    if float(t.get("crossing_weight", 1.0)) != 1.0:
        late["crossing_penalty"] = PAPER_PENALTY * float(t["crossing_weight"])
    start = int(t.get("offset_path_penalty_from", 0) or 0)
    if late and start:
        return always, (Phase(at_step=start, reward=late),)
    return {**always, **late}, ()


def _check_weights(reward: dict, phases) -> None:
    from rllabel.errors import RLLabelError

    for terms in [reward] + [p.reward for p in phases]:
        for name in ("occlusion_penalty", "crossing_penalty"):
            if name in terms and not float(terms[name]) > 0:
                label = "occlusion weight" if name == "occlusion_penalty" else "crossing weight"
                raise RLLabelError(f"the {label} must be positive: {name} = {terms[name]}")


def train_config(dataset: str, preset: str = "faithful", recipe: str = "mlagents", **overrides) -> TrainConfig:
    """Defaults per data set; ``paper-text`` uses the paper's curriculum (NBA 2 -> 10 in steps of 2);
    ``recipe='legacy'`` applies :data:`LEGACY_PPO`, ``recipe='rllabel'`` :data:`RLLABEL_PPO`. The flat reward
    settings of :data:`LEGACY_REWARD_FIELDS` are accepted and become :attr:`TrainConfig.reward` and phases."""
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
    legacy = {k: overrides.pop(k) for k in LEGACY_REWARD_FIELDS if k in overrides}
    if legacy:
        reward, phases = reward_from_legacy(legacy)
        overrides["reward"] = {**overrides.get("reward", {}), **reward}
        overrides["phases"] = tuple(overrides.get("phases", ())) + phases
    cfg = replace(cfg, **overrides) if overrides else cfg
    _check_weights(cfg.reward, cfg.phases)
    return cfg


def config_from_dict(t: dict) -> TrainConfig:
    """A :class:`TrainConfig` from a run's ``config.json`` ``train`` entry; a run recorded before a field existed
    gets the value it actually ran with (:data:`LEGACY_PPO` for the PPO settings, older model defaults, the flat
    reward weights as :attr:`TrainConfig.reward` and phases, the flat research settings as
    :attr:`TrainConfig.experiment`)."""
    t = dict(t)
    experiment = t.get("experiment")
    if not isinstance(experiment, ExperimentConfig):
        flat = {k: t.pop(k) for k in EXPERIMENT_FIELDS if k in t}
        t["experiment"] = ExperimentConfig.from_dict({**flat, **(experiment or {})})
    legacy = "buffer_size" not in t
    known = set(TrainConfig.__dataclass_fields__)
    if legacy:
        for k, v in LEGACY_PPO.items():
            if k != "model" and k not in t:
                t[k] = v
    t.setdefault("ratio", "joint")  # runs recorded before the field existed used the joint ratio
    t["model"] = ModelConfig.from_dict(t.get("model", {}))
    if "reward" not in t:
        t["reward"], t["phases"] = reward_from_legacy(t)
    else:
        t["phases"] = tuple(p if isinstance(p, Phase) else Phase(**p) for p in t.get("phases", ()))
    for k in ("curriculum",):
        if k in t:
            t[k] = tuple(tuple(c) for c in t[k])
    for k in ("yaw_range", "pitch_range", "augment"):
        if k in t:
            t[k] = tuple(t[k])
    return TrainConfig(**{k: v for k, v in t.items() if k in known})


def active_phases(cfg: TrainConfig, step: int) -> list:
    """The phases that have begun by ``step``, in order of their start."""
    return sorted((p for p in cfg.phases if p.start(cfg.total_steps) <= step), key=lambda p: p.start(cfg.total_steps))


def reward_terms_at(cfg: TrainConfig, step: int) -> dict:
    """The training reward's overrides in force at ``step``: the run's, then each begun phase's."""
    terms = dict(cfg.reward)
    for p in active_phases(cfg, step):
        terms.update(p.reward)
    return terms


def schedule_fraction(cfg: TrainConfig, step: int) -> float:
    """How far the schedules have decayed at ``step``: over the last begun phase's length, else the run's."""
    length = cfg.schedule_steps or cfg.total_steps
    for p in active_phases(cfg, step):
        if p.schedule_steps:
            length = p.schedule_steps
    return step / max(length, 1)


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
