"""The masked GAE gives TorchRL's GAE on every entry the loss reads, with far fewer critic calls."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.collectors import Collector

from rllabel.envs.config import env_config
from rllabel.envs.label_env import LabelPlacementEnv
from rllabel.models.policy import ModelConfig, dims_from_env, make_actor, make_critic
from rllabel.training.advantages import masked_gae, torchrl_gae
from rllabel.training.ppo import _agent_dones
from tests.conftest import enter_leave_scene, line_scene


def test_masked_gae_equals_torchrl_gae_on_controlled_agents():
    torch.manual_seed(0)
    scenes = [enter_leave_scene(), line_scene(3, frames=60)]  # objects appear and leave; episodes end inside the batch
    env = LabelPlacementEnv(scenes, "court", env_config("nba"), num_envs=3, seed=1, action_clip=3.0)
    env.world.num_controlled = 2  # some present labels are not controlled
    cfg = ModelConfig(embed=16, hidden=32)
    dims = dims_from_env(env)
    actor, critic = make_actor(*dims, cfg), make_critic(dims[0], dims[1], cfg)
    collector = Collector(env, actor, frames_per_batch=3 * 40, total_frames=-1, auto_register_policy_transforms=False)
    data = next(iter(collector))
    collector.shutdown()
    _agent_dones(data)
    assert data["next", "done"].any() and (~data["agents", "mask"] & data["agents", "mask"].any(-1, keepdim=True)).any()
    ref = data.clone()
    gae = torchrl_gae(critic, 0.995, 0.95)
    with torch.no_grad():
        gae(ref)
    mine = data.clone()
    masked_gae(mine, critic, 0.995, 0.95)
    m = data["agents", "mask"]
    for key in (("agents", "state_value"), ("agents", "advantage"), ("agents", "value_target")):
        assert torch.allclose(mine[key][m], ref[key][m], atol=1e-5), key
