"""The records the label-placement world hands out: observations, scene views, per-step samples, step results.

They live apart from ``world.py`` so that placement methods (the baselines, the authors' adapter) can read a
world's state without importing the world itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rllabel.geometry.camera import Camera


@dataclass
class Observation:
    """What each label sees at a decision."""

    self_features: np.ndarray
    """[B, M, frame_stack * 18] stacked self vectors, newest first."""
    neighbours: np.ndarray
    """[B, M, K, 13]"""
    neighbour_mask: np.ndarray
    """[B, M, K] bool"""
    agent_mask: np.ndarray
    """[B, M] bool: the policy controls this label now (present and within the curriculum's count)."""
    present: np.ndarray
    """[B, M] bool: the slot holds an object now."""


@dataclass
class SceneView:
    """The current state of every scene, for policies that reason about geometry (the force baselines)."""

    camera: Camera
    object_pos: np.ndarray
    """[B, M, 2] ground positions."""
    object_vel: np.ndarray
    """[B, M, 2] object velocities from the data (m/s)."""
    present: np.ndarray
    """[B, M] bool."""
    offsets: np.ndarray
    """[B, M, 2] label offsets from the point above each object."""
    rel_vel: np.ndarray
    """[B, M, 2] label velocities relative to their objects."""
    controlled: np.ndarray
    """[B, M] bool: labels the policy may move."""


@dataclass
class Samples:
    """Per-physics-step record of the last decision, the input of rewards and metrics."""

    object_pos: np.ndarray
    """[B, S, M, 2]"""
    present: np.ndarray
    """[B, S, M]"""
    offsets: np.ndarray
    """[B, S, M, 2] label offsets from the point above the object."""
    rel_vel: np.ndarray
    """[B, S, M, 2] label velocity relative to its object."""
    label_pos: np.ndarray
    """[B, S, M, 3] panel centres."""
    first_hit: np.ndarray
    """[B, S, M, R] first target of each occlusion ray (see geometry.occlusion)."""
    crossings: np.ndarray
    """[B, S, M] leader lines crossed."""
    covers_own: np.ndarray | None = None
    """[B, S, M] bool: a ray of the label hits its own object (computed only when the reward counts it)."""


@dataclass
class StepResult:
    reward_occlusion: np.ndarray
    """[B, M] sum over the decision's physics steps of the occlusion term."""
    reward_crossing: np.ndarray
    reward_movement: np.ndarray
    occlusions: np.ndarray
    """[B, M] occlusion count (0, 1 or 2 per step) summed over the decision's physics steps."""
    crossings: np.ndarray
    """[B, M] crossings summed over the decision's physics steps."""
    controlled: np.ndarray
    """[B, M] agents that were controlled during the decision (their reward counts)."""
    done: np.ndarray
    """[B] the scene has ended (truncation: the episode is a fixed-length recording)."""

    @property
    def reward(self) -> np.ndarray:
        return self.reward_occlusion + self.reward_crossing + self.reward_movement
