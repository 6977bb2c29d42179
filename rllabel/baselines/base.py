"""The interface every placement method shares: the learned policy, and the baselines beside it.

A method is called once per control period on the batched state and returns, for every label slot,
either an *action* (velocity change in [-1, 1]^2, applied through the label dynamics like the learned
policy's) or an *offset* (a kinematic target position, for methods such as the authors' Force baseline
that move labels directly every physics frame). The evaluation harness drives both kinds through the
same MuJoCo slider joints and measures them identically.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from rllabel.envs.types import Observation, SceneView


class PlacementPolicy(Protocol):
    """What the evaluation harness needs from a method."""

    name: str
    output: str
    """'action' (velocity changes through the dynamics) or 'offset' (kinematic label positions)."""
    control_period: int
    """Physics steps between calls: the decision length (5) for 'action' methods, 1 for per-frame methods."""
    square_half: float | None
    """For 'offset' methods, the half-side of the square their offsets are clamped to."""

    def reset(self, num_envs: int, num_slots: int) -> None:
        """Forget any internal state (new episodes in every environment)."""

    def __call__(self, obs: Observation | None, view: SceneView) -> np.ndarray:
        """Actions or offsets [B, M, 2] for every slot (ignored where a slot is not controlled)."""
