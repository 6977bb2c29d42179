"""The label-placement task: numpy world, TorchRL environment and their configuration."""

from __future__ import annotations

from rllabel.envs.config import LabelEnvConfig, env_config
from rllabel.errors import RLLabelError
from rllabel.profiles import profile

SPLITS = ("train", "val", "test", "all")


def split_indices(dataset, split: str) -> list[int]:
    """Scene indices of ``split`` ('train', 'val', 'test' or 'all') of a loaded dataset."""
    if split == "all":
        return list(range(len(dataset.scenes)))
    if split not in dataset.splits:
        raise RLLabelError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    return list(dataset.splits[split])


def config_for(dataset, preset: str = "faithful", **overrides) -> LabelEnvConfig:
    """The faithful configuration of a loaded dataset: NBA settings for courts, STU settings for campuses."""
    return env_config(profile(dataset).key, preset, **overrides)


def make_env(dataset, split: str = "train", num_envs: int = 16, seed: int = 0, preset: str = "faithful",
             config: LabelEnvConfig | None = None, action_clip: float = 1.0, **overrides):
    """A :class:`LabelPlacementEnv` over ``split``'s scenes of ``dataset`` (a loaded Dataset); ``action_clip``
    is the policy head's raw action range (see LabelPlacementEnv)."""
    from rllabel.envs.label_env import LabelPlacementEnv

    ids = split_indices(dataset, split)
    if not ids:
        raise RLLabelError(f"split {split!r} of {dataset.name} has no scenes")
    cfg = config or config_for(dataset, preset, **overrides)
    scenes = [dataset.scenes[i] for i in ids]
    return LabelPlacementEnv(scenes, dataset.kind, cfg, num_envs=num_envs, seed=seed, action_clip=action_clip)


__all__ = ["LabelEnvConfig", "env_config", "config_for", "make_env", "split_indices", "SPLITS"]
