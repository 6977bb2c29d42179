"""The PettingZoo and Gymnasium views pass their libraries' API and seed tests, with agents entering and leaving."""

from __future__ import annotations

import warnings

import numpy as np
from pettingzoo.test import parallel_api_test, parallel_seed_test

from rllabel.data.registry import Dataset
from rllabel.envs.pettingzoo import LabelPlacementParallelEnv
from tests.conftest import enter_leave_scene, line_scene


def _ds():
    scenes = [enter_leave_scene(), line_scene(4, frames=60), enter_leave_scene(), line_scene(3)]
    return Dataset("toy", "court", scenes, {"train": [0, 1], "val": [2], "test": [3]}, synthetic=True)


def test_parallel_api():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 'not all possible agents finished': other scenes' objects
        parallel_api_test(LabelPlacementParallelEnv(_ds()), num_cycles=200)


def test_parallel_seed():
    parallel_seed_test(lambda: LabelPlacementParallelEnv(_ds()), num_cycles=100)


def test_agents_enter_and_leave_with_their_objects():
    env = LabelPlacementParallelEnv(_ds(), scene=0)  # a present, b enters at frame 30, c leaves at frame 60
    obs, _ = env.reset(seed=1)
    assert sorted(env.agents) == ["a", "c"]
    seen, ended = set(env.agents), {}
    while env.agents:
        obs, rew, term, trunc, info = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        seen |= set(env.agents)
        ended.update({a: ("terminated" if term[a] else "truncated") for a in term if term[a] or trunc[a]})
        assert all(np.isfinite(r) for r in rew.values())
    assert seen == {"a", "b", "c"} and ended == {"a": "truncated", "b": "truncated", "c": "terminated"}


def test_gymnasium_single_label_view():
    from gymnasium.utils.env_checker import check_env

    from rllabel.envs.gymnasium import SingleLabelEnv

    env = SingleLabelEnv(_ds(), others="force")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    total, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        total, steps = total + r, steps + 1
        if term or trunc:
            break
    assert steps > 10 and np.isfinite(total) and env.observation_space.contains(obs)
