"""The residual variant's base policy, injected into the task rather than imported by it.

With ``LabelEnvConfig.residual_force`` set, every action corrects a base policy's proposal, and the proposal
is part of each label's observation. The base is the tuned force baseline, which lives above the task in
``rllabel.baselines``; the task (``rllabel.envs``) must not import its own baselines, so the baselines
package registers a factory here when it is imported, and :class:`~rllabel.envs.world.LabelWorld` asks for it.
Everything that makes residual configurations (the learned-policy loader, training, the look-ahead
experiments) imports ``rllabel.baselines``, so the factory is there whenever a residual world is built.
"""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from rllabel.envs.config import LabelEnvConfig
from rllabel.envs.types import SceneView
from rllabel.errors import RLLabelError


class ResidualBase(Protocol):
    """What the residual world needs from its base policy: a pure proposal, the smoothing state passed in."""

    def propose(self, view: SceneView, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Actions [B, M, 2] in [-1, 1] and the new state [B, M, 2] from the scene and the previous state."""


_FACTORY: list[Callable[[LabelEnvConfig], ResidualBase]] = []


def register_residual_base(factory: Callable[[LabelEnvConfig], ResidualBase]) -> None:
    """Make ``factory(config)`` the base policy of residual worlds (``rllabel.baselines`` does on import)."""
    _FACTORY[:] = [factory]


def residual_base(config: LabelEnvConfig) -> ResidualBase:
    """The base policy for ``config.residual_force``; a clear error when no factory was registered."""
    if not _FACTORY:
        raise RLLabelError(f"residual_force={config.residual_force!r} needs its base policy: import rllabel.baselines "
                           "first (it registers the tuned force baseline)")
    return _FACTORY[0](config)
