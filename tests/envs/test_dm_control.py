"""The dm_control environment: dm_env's own conformance tests, and the TorchRL environment's rewards.

``EnvironmentTestMixin`` (from ``dm_env.test_utils``) checks reset/step/spec conformance, FIRST/MID/LAST
ordering and that every value matches its spec; its action sequence here is longer than an episode so the
end-of-episode contract is exercised too.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import dm_env  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from absl.testing import absltest  # noqa: E402
from dm_env import test_utils  # noqa: E402

from rllabel.data.registry import Dataset  # noqa: E402
from rllabel.envs.dm_control import load  # noqa: E402
from rllabel.errors import RLLabelError  # noqa: E402
from tests.conftest import enter_leave_scene, line_scene  # noqa: E402

def _dataset() -> Dataset:
    scenes = [line_scene(4, frames=31, spacing=0.7), enter_leave_scene(frames=41)]
    return Dataset("tiny-court", "court", scenes, {"train": [0, 1], "val": [], "test": []}, synthetic=True)


class LabelPlacementConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return load(_dataset(), split="train", max_labels=5, random=0)

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(40):  # more than one episode: LAST, then FIRST again
            yield rng.uniform(-1, 1, (5, 2))


def test_specs_steps_and_episode_end():
    env = load(_dataset(), scene=1, max_labels=5, random=1)
    assert env.action_spec().shape == (5, 2) and env.reward_spec().shape == (5,)
    assert env.control_timestep() == pytest.approx(0.1)
    ts = env.reset()
    assert ts.first() and ts.observation["label_mask"].sum() == 2  # object b enters at row 30 (1.2 s)
    steps, zero, present = 0, np.zeros((5, 2)), []
    while not ts.last():
        mask = ts.observation["label_mask"]
        ts = env.step(zero)
        steps += 1
        assert (ts.reward[~mask] == 0).all() and (ts.reward[mask] != 0).all()  # empty slots earn nothing
        present.append(int(ts.observation["label_mask"].sum()))
    assert present[:11] == [2] * 11 and present[12:] == [3] * 4, present
    assert steps == 16 and ts.discount == 1.0  # 41 rows at 25 Hz = 1.6 s: a time limit, not a terminal state
    assert env.physics.time() == pytest.approx(1.6)
    assert env.physics.data.qpos.shape == (10,)  # dm_control's MjData mirrors the labels' slide joints
    with pytest.raises(RLLabelError, match="shape"):
        env.reset()
        env.step(np.zeros((4, 2)))
    with pytest.raises(RLLabelError, match="slots"):
        load(_dataset(), max_labels=2)


def test_rewards_equal_the_torchrl_environment_for_the_same_actions():
    import torch
    from tensordict import TensorDict

    from rllabel.envs import config_for
    from rllabel.envs.label_env import LabelPlacementEnv

    ds = _dataset()
    env = load(ds, scene=0, max_labels=4)
    trl = LabelPlacementEnv([ds.scenes[0]], ds.kind, config_for(ds), num_envs=1, seed=0, num_slots=4)
    ts, td = env.reset(), trl.reset()
    np.testing.assert_allclose(ts.observation["own"], td["agents", "observation", "own"][0].numpy())
    rng = np.random.default_rng(3)
    for _ in range(8):
        action = rng.uniform(-1, 1, (4, 2))
        ts = env.step(action)
        td = trl.step(TensorDict({"agents": TensorDict({"action": torch.tensor(action[None], dtype=torch.float32)},
                                                       batch_size=[1, 4])}, batch_size=[1]))
        expected = td["next", "agents", "reward"][0, :, 0].numpy()
        np.testing.assert_allclose(ts.reward, expected, rtol=1e-5, atol=1e-6)
        td = td["next"]
    assert ts.step_type == dm_env.StepType.MID
