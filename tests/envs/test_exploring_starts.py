"""Exploring starts: training episodes may start labels away from their objects; scoring never does."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rllabel.data.registry import load_dataset
from rllabel.envs import config_for
from rllabel.envs.factory import make_world
from rllabel.training.ppo import faithful_config


def _world(initial_offset):
    ds = load_dataset("synthetic-court")
    cfg = replace(config_for(ds), initial_offset=initial_offset)
    world = make_world(ds.scenes[:3], ds.kind, cfg, seed=0)
    world.reset(scene_ids=np.arange(3))
    return world, cfg


def test_labels_start_above_their_objects_by_default():
    world, _ = _world(0.0)
    assert np.all(world.physics.offsets == 0.0)


def test_exploring_starts_spread_labels_within_the_square():
    world, cfg = _world(0.5)
    off = world.physics.offsets
    limit = 0.5 * cfg.layout.square_half
    assert np.all(np.abs(off) <= limit + 1e-12)
    assert np.abs(off).max() > 0.5 * limit  # spread, not a constant nudge


def test_scoring_configuration_turns_exploring_starts_off():
    _, cfg = _world(1.0)
    assert faithful_config(cfg).initial_offset == 0.0
