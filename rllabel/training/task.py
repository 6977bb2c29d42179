"""What a training run learns on: the training scenes, the task's configurations, the environment, collection.

Three environment configurations, each named for what it is, none built by undoing another:
``scoring`` is the paper's task (the data set's faithful reward and viewpoint) with the run's observation,
which validation scores with; ``training`` adds the recipe's training-only settings (viewpoint randomisation,
exploring starts); :meth:`TrainingTask.reward_at` gives the training reward in force at a step, from the
recipe's reward terms and phases (:func:`rllabel.training.config.reward_terms_at`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import torch
from tensordict import TensorDict
from torchrl.collectors import Collector

from rllabel.data.augment import training_scenes
from rllabel.envs import config_for, make_env, split_indices
from rllabel.errors import RLLabelError
from rllabel.profiles import profile
from rllabel.training.config import TrainConfig, reward_terms_at

PAPER_TRAIN_SCENES = 16
"""The paper's train scenes come first in the train split (augmented and extra copies after them)."""


@dataclass
class TrainingTask:
    """The data, the configurations and the environment of one run."""

    dataset: object
    cfg: TrainConfig
    scoring: object
    training: object
    env: object
    val_ids: list
    train_ids: list
    selection: list = field(default_factory=list)
    """Further validation sets from a suite's validation part: (name, dataset, scene ids, scoring config)."""

    def reward_at(self, step: int):
        """The training environment's configuration with the reward in force at ``step``."""
        terms = reward_terms_at(self.cfg, step)
        return replace(self.training, reward=replace(self.training.reward, **terms)) if terms else self.training

    def switch_to(self, step: int) -> None:
        """Point the training scenes at the reward in force at ``step`` (phases begin at updates)."""
        self.env.world.config = self.reward_at(step)


def scoring_config(dataset, cfg: TrainConfig):
    """The paper's task with the run's observation and residual settings: what validation scores with."""
    residual = profile(dataset).key if cfg.experiment.residual else None
    env_cfg = config_for(dataset, residual_force=residual,
                         residual_dead_band=cfg.experiment.residual_dead_band if residual else 0.0)
    if cfg.overlap_feature or cfg.crossing_feature or cfg.observation_frame != "view":
        env_cfg = replace(env_cfg, observation=replace(env_cfg.observation, overlap=cfg.overlap_feature,
                                                       crossing=cfg.crossing_feature, frame=cfg.observation_frame))
    return env_cfg


def build_task(dataset, cfg: TrainConfig) -> TrainingTask:
    """Training scenes (extra and augmented ones join the train split only), configurations, environment."""
    if cfg.experiment.teacher_passes and not cfg.experiment.residual:
        raise RLLabelError("the look-ahead teacher corrects the force baseline: teacher_passes needs residual")
    if cfg.workers > 1 and any(p.start(cfg.total_steps) > 0 for p in cfg.phases):
        raise RLLabelError("collection in several processes cannot switch reward terms on late; "
                           "set run.workers = 1 or start every phase at step 0")
    dataset = training_scenes(dataset, cfg.extra_train, cfg.augment, **procedural_args(cfg))
    scoring = scoring_config(dataset, cfg)
    # Only the training environment has exploring starts and viewpoint randomisation.
    training = replace(scoring, yaw_range=cfg.yaw_range, pitch_range=cfg.pitch_range, initial_offset=cfg.initial_offset)
    task = TrainingTask(dataset, cfg, scoring, training, None, split_indices(dataset, "val"),
                        split_indices(dataset, "train")[:PAPER_TRAIN_SCENES])
    task.env = make_env(dataset, "train", num_envs=cfg.num_envs, seed=cfg.seed, config=task.reward_at(0),
                        action_clip=cfg.model.action_clip)
    if cfg.select_suite:
        task.selection = suite_selection(cfg.select_suite, dataset, scoring)
    return task


def suite_selection(spec: str, dataset, scoring) -> list:
    """The ``part = "val"`` entries of a suite whose scenes are of ``dataset``'s kind, ready to score.

    Only the validation part is built, so no checkpoint is ever chosen on a suite's test scenes.
    """
    from rllabel.evaluation.suite import build_entry, load_suite

    out = []
    for entry in load_suite(spec).entries:
        if entry.part != "val":
            continue
        built = build_entry(entry)
        if built.dataset.kind != dataset.kind:
            continue
        env_cfg = replace(scoring, **built.overrides) if built.overrides else scoring
        out.append((entry.name, built.dataset, split_indices(built.dataset, built.split), env_cfg))
    if not out:
        raise RLLabelError(f"suite {spec!r} has no validation entries of {dataset.name}'s kind ({dataset.kind})")
    return out


def procedural_args(cfg: TrainConfig) -> dict:
    """The procedural-scene arguments of :func:`rllabel.data.augment.training_scenes` for a configuration."""
    return {"procedural": cfg.procedural_scenes, "procedural_seed": cfg.procedural_seed,
            "procedural_params": cfg.procedural or None}


def agent_dones(data: TensorDict) -> None:
    """Per-agent done/terminated [B, T, M, 1]: the episode's, or the label's object leaving the scene."""
    mask = data["agents", "mask"]
    next_mask = data["next", "agents", "mask"]
    done = data["next", "done"].unsqueeze(-2).expand(*mask.shape, 1)
    term = data["next", "terminated"].unsqueeze(-2).expand(*mask.shape, 1)
    left = (mask & ~next_mask).unsqueeze(-1)
    data.set(("next", "agents", "done"), done | left)
    data.set(("next", "agents", "terminated"), term | left)


class EnvFactory:
    """Builds a training environment inside a collector worker process (picklable: data loaded there)."""

    def __init__(self, dataset_name: str, num_envs: int, seed: int, config, augment: tuple[str, ...] = (),
                 extra_train: str = "", procedural: dict | None = None):
        self.dataset_name, self.num_envs, self.seed, self.config = dataset_name, num_envs, seed, config
        self.augment, self.extra_train, self.procedural = augment, extra_train, procedural or {}

    def __call__(self):
        from rllabel.data import load_dataset

        torch.set_num_threads(1)
        dataset = training_scenes(load_dataset(self.dataset_name), self.extra_train, self.augment, **self.procedural)
        return make_env(dataset, "train", num_envs=self.num_envs, seed=self.seed, config=self.config)


def make_collector(dataset, env, actor, env_cfg, cfg: TrainConfig):
    """TorchRL's single-process ``Collector``, or a ``MultiSyncCollector`` over ``cfg.workers`` processes."""
    frames = cfg.num_envs * cfg.horizon
    if cfg.workers <= 1:
        return Collector(env, actor, frames_per_batch=frames, total_frames=-1, auto_register_policy_transforms=False)
    from torchrl.collectors import MultiSyncCollector

    if len({n for _, n in cfg.curriculum}) > 1:
        raise RLLabelError("collection in several processes cannot follow the curriculum; set ppo.curriculum = \"all\"")
    if cfg.num_envs % cfg.workers:
        raise RLLabelError(f"ppo.num_envs {cfg.num_envs} must be a multiple of run.workers {cfg.workers}")
    factories = [EnvFactory(dataset.name, cfg.num_envs // cfg.workers, cfg.seed + 1000 * i, env_cfg, cfg.augment,
                            cfg.extra_train, procedural_args(cfg)) for i in range(cfg.workers)]
    return MultiSyncCollector(factories, actor, frames_per_batch=frames, total_frames=-1)


def resolve_device(name: str) -> torch.device:
    """'cpu', 'cuda' (an error when there is none) or 'auto' (cuda when available)."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cpu":
        return torch.device("cpu")
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise RLLabelError(f"device {name!r}: this machine has no CUDA GPU that torch {torch.__version__} can "
                               "use; use --device cpu or auto")
        return torch.device(name)
    raise RLLabelError(f"unknown device {name!r}; expected cpu, cuda or auto")
