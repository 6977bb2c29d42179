"""The networks' configuration, apart from the networks: reading a recipe or a run's settings needs no torch."""

from __future__ import annotations

from dataclasses import dataclass

from rllabel.errors import RLLabelError

HEADS = ("clipped-normal", "tanh-normal")
ACTION_CLIP = 3.0
"""The 'clipped-normal' head's environment action is clip(x, -ACTION_CLIP, ACTION_CLIP) / ACTION_CLIP."""
LEGACY_MODEL = {"activation": "relu", "head": "tanh-normal"}
"""What a checkpoint written before these fields existed was trained with."""


@dataclass(frozen=True)
class ModelConfig:
    """Sizes and heads of the networks (defaults: the authors' implementation)."""

    embed: int = 128
    """Self and neighbour embedding width."""
    heads: int = 4
    """Attention heads."""
    hidden: int = 256
    """Width of the MLP after the concatenation."""
    layers: int = 2
    """Depth of that MLP."""
    init_log_std: float = 0.0
    """Initial log standard deviation of the Gaussian policy (ML-Agents: 0)."""
    activation: str = "swish"
    """Hidden activation: 'swish' (ML-Agents) or 'relu'."""
    head: str = "clipped-normal"
    """'clipped-normal' (ML-Agents: Gaussian sample x, environment action clip(x, -3, 3) / 3) or
    'tanh-normal' (a TanhNormal whose samples already lie in [-1, 1])."""
    input_norm: bool = False
    """rllabel's option (the authors' YAML has ``normalize: False``): standardise every input feature by
    fixed statistics measured once on the train scenes before training, as part of the networks (so the
    checkpoint, the ONNX export and the runtime carry it)."""

    def __post_init__(self):
        if self.head not in HEADS:
            raise RLLabelError(f"unknown policy head {self.head!r}; expected one of {', '.join(HEADS)}")
        if self.embed % self.heads:
            raise RLLabelError(f"embedding width {self.embed} is not a multiple of the {self.heads} attention heads")

    @property
    def action_clip(self) -> float:
        """Raw actions are mapped to clip(x, -c, c) / c before they reach the simulation (1 = already in range)."""
        return ACTION_CLIP if self.head == "clipped-normal" else 1.0

    @classmethod
    def from_dict(cls, d: dict) -> "ModelConfig":
        """From a checkpoint's or config.json's ``model`` entry; entries older files lack get their old values."""
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{**LEGACY_MODEL, **{k: v for k, v in d.items() if k in known}})
