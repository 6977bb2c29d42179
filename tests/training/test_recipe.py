"""The ML-Agents recipe: the Gaussian head's log-prob and clipping, the schedules, and a scaled-down run that
learns."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rllabel.data.registry import Dataset
from rllabel.envs import config_for
from rllabel.models.policy import (ACTION, LearnedPolicy, ModelConfig, actor_net, env_actions, make_actor)
from rllabel.training.config import LEGACY_PPO, config_from_dict, linear, schedules, train_config
from rllabel.training.ppo import faithful_config, method_score, train
from tests.conftest import line_scene

OWN, NEIGH = 54, 13


def _obs(n=5, k=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict({"agents": TensorDict({"observation": TensorDict({
        "own": torch.randn(n, OWN, generator=g), "neighbours": torch.randn(n, k, NEIGH, generator=g),
        "neighbour_mask": torch.ones(n, k, dtype=torch.bool)}, batch_size=[n])}, batch_size=[n])}, batch_size=[])


def test_gaussian_head_log_prob_is_the_normal_density_of_the_raw_sample():
    actor = make_actor(OWN, NEIGH, 2, ModelConfig(embed=16, hidden=32))
    td = _obs()
    with set_exploration_type(ExplorationType.RANDOM):
        actor(td)
    x = td[ACTION]
    loc, scale = td["agents", "loc"], td["agents", "scale"]
    assert torch.allclose(scale, torch.ones_like(scale))  # log-std starts at 0
    hand = (-((x - loc) ** 2) / (2 * scale ** 2) - torch.log(scale) - 0.5 * math.log(2 * math.pi)).sum(-1)
    assert torch.allclose(td["agents", "action_log_prob"], hand, atol=1e-5)


def test_per_component_ratio_clips_each_action_component_as_ml_agents():
    """ML-Agents' trust_region_policy_loss: one ratio per component, each clipped; TorchRL's ClipPPOLoss on
    the per-component actor gives their mean (the sum over components, halved), the entropy averaged too."""
    from torchrl.objectives import ClipPPOLoss

    from rllabel.models.policy import make_critic
    from rllabel.training.advantages import KEYS

    torch.manual_seed(0)
    cfg = ModelConfig(embed=16, hidden=32)
    actor = make_actor(OWN, NEIGH, 2, cfg, per_component_log_prob=True)
    td = _obs(n=64)
    td.batch_size = [64]
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        actor(td)
    assert td["agents", "action_log_prob"].shape == (64, 2)
    old = td["agents", "action_log_prob"] + 0.4 * torch.randn(64, 2)  # a policy that has moved on
    td["agents", "action_log_prob"] = old
    td["agents", "advantage"] = torch.randn(64, 1)
    td["agents", "value_target"] = torch.randn(64, 1)
    loss = ClipPPOLoss(actor, make_critic(OWN, NEIGH, cfg), clip_epsilon=0.2, entropy_coeff=0.01,
                       normalize_advantage=False)
    loss.set_keys(**KEYS)
    out = loss(td.clone())
    loc, scale, x = td["agents", "loc"], td["agents", "scale"], td[ACTION]
    log_p = -((x - loc) ** 2) / (2 * scale ** 2) - torch.log(scale) - 0.5 * math.log(2 * math.pi)
    r = (log_p - old).exp()
    adv = td["agents", "advantage"]
    per_component = torch.min(r * adv, r.clamp(0.8, 1.2) * adv)  # [64, 2]
    objective = float(out["loss_objective"].detach())
    assert objective == pytest.approx(float(-per_component.sum(-1).mean() / 2), abs=1e-6)
    joint = (log_p.sum(-1, keepdim=True) - old.sum(-1, keepdim=True)).exp()
    joint_loss = -torch.min(joint * adv, joint.clamp(0.8, 1.2) * adv).mean()
    assert abs(objective - float(joint_loss)) > 1e-3  # not the joint ratio
    entropy = 0.5 * math.log(2 * math.pi * math.e) + torch.log(scale)
    assert float(out["loss_entropy"].detach()) == pytest.approx(float(-0.01 * entropy.mean()), abs=1e-6)


def test_deterministic_action_is_the_mean_clipped_to_three_and_divided_by_three():
    cfg = ModelConfig(embed=16, hidden=32)
    actor = make_actor(OWN, NEIGH, 2, cfg)
    net = actor_net(actor)
    with torch.no_grad():
        net.loc.weight.zero_()
        net.loc.bias.copy_(torch.tensor([5.0, -1.5]))
    assert cfg.action_clip == 3.0
    assert np.allclose(env_actions(np.array([5.0, -1.5, -7.0]), 3.0), [1.0, -0.5, -1.0])

    class Obs:  # what LearnedPolicy reads from a world's observation
        self_features = np.zeros((1, 3, OWN)); neighbours = np.zeros((1, 3, 4, NEIGH))
        neighbour_mask = np.ones((1, 3, 4), bool); agent_mask = np.ones((1, 3), bool)

    a = LearnedPolicy(actor)(Obs(), None)
    assert np.allclose(a, [[1.0, -0.5]] * 3, atol=1e-6)
    # The tanh head keeps its own mapping.
    tanh = make_actor(OWN, NEIGH, 2, ModelConfig(embed=16, hidden=32, head="tanh-normal"))
    assert actor_net(tanh).action_clip == 1.0


def test_environment_maps_raw_actions_like_the_authors(monkeypatch):
    from rllabel.envs.label_env import LabelPlacementEnv

    from rllabel.envs.config import env_config

    env = LabelPlacementEnv([line_scene(3)], "court", env_config("nba"), num_envs=1, action_clip=3.0)
    td = env.reset()
    seen = {}
    real = env.world.step

    def spy(a):
        seen["a"] = a.copy()
        return real(a)

    monkeypatch.setattr(env.world, "step", spy)
    td["agents", "action"] = torch.tensor([[[4.5, -1.5], [0.3, 0.0], [-9.0, 3.0]]])
    env.step(td)
    assert np.allclose(seen["a"], [[[1.0, -0.5], [0.1, 0.0], [-1.0, 1.0]]])


def test_schedules_decay_linearly_to_their_final_values():
    cfg = train_config("nba")
    assert (cfg.buffer_size, cfg.minibatch, cfg.horizon, cfg.epochs, cfg.max_grad_norm) == (204_800, 1024, 256, 3, 0.0)
    assert train_config("stu").horizon == 128 and train_config("stu").entropy == 0.001
    s0, s_half, s1 = schedules(cfg, 0.0), schedules(cfg, 0.5), schedules(cfg, 1.0)
    assert s0 == pytest.approx({"lr": 3e-4, "clip": 0.2, "entropy": 0.002})
    assert s_half == pytest.approx({"lr": 1.5e-4, "clip": 0.15, "entropy": (0.002 + 1e-5) / 2}, rel=1e-6)
    assert s1 == pytest.approx({"lr": 1e-10, "clip": 0.1, "entropy": 1e-5})
    legacy = train_config("nba", recipe="legacy")
    assert schedules(legacy, 0.9)["clip"] == 0.2 and schedules(legacy, 0.9)["entropy"] == 0.002
    assert linear(1.0, None, 0.7) == 1.0


def test_old_run_configs_resume_with_the_settings_they_ran_with():
    old = {"total_steps": 100, "num_envs": 64, "horizon": 64, "minibatch": 2048, "curriculum": [[0.0, 3]],
           "model": {"embed": 32, "heads": 4, "hidden": 64, "layers": 2, "init_log_std": -0.5}}
    cfg = config_from_dict(old)
    assert cfg.buffer_size == 0 and cfg.value_loss == "smooth_l1" and cfg.max_grad_norm == 1.0
    assert cfg.model.head == "tanh-normal" and cfg.model.activation == "relu" and cfg.model.embed == 32
    assert LEGACY_PPO["clip_value"] is False
    assert cfg.ratio == "joint"  # recorded before the per-component ratio existed
    assert train_config("nba").ratio == "per-component" and train_config("nba", recipe="legacy").ratio == "joint"


def test_old_flat_research_settings_load_into_the_experiment_block():
    """Run folders and checkpoints written before the block stored the research variants among the settings."""
    from rllabel.training.experiment import ExperimentConfig

    old = {**train_config("nba").to_dict(), "residual": True, "teacher_passes": 2}
    del old["experiment"]
    cfg = config_from_dict(old)
    assert cfg.experiment == ExperimentConfig(residual=True, teacher_passes=2)
    assert not hasattr(cfg, "residual") and not hasattr(cfg, "teacher_passes")
    assert cfg.to_dict()["experiment"]["teacher_passes"] == 2 and "residual" not in cfg.to_dict()
    assert config_from_dict(cfg.to_dict()) == cfg  # the new form reads back as written


def test_rllabel_recipe_sets_its_measured_settings_beside_the_authors():
    cfg = train_config("nba", recipe="rllabel")
    assert (cfg.gamma, cfg.minibatch, cfg.buffer_size, cfg.clip_value) == (0.9, 256, 20_480, False)
    assert cfg.model.input_norm and (cfg.model.embed, cfg.model.hidden) == (32, 64)
    assert cfg.curriculum == ((0.0, 10 ** 6),)  # every label from the start
    assert cfg.augment == ("mirror", "reverse")
    from rllabel.training.recipe import load_recipe  # data.augment = [] turns it off; no key keeps the recipe's

    assert load_recipe("nba", ["data.augment=[]"]).config.augment == () and load_recipe("nba").config.augment == cfg.augment
    assert cfg.ratio == "per-component" and cfg.entropy == 0.002  # the rest is the authors' recipe
    assert train_config("stu", recipe="rllabel").horizon == 128


def _crowd():
    scenes = [line_scene(4, frames=76, spacing=0.8, speed=0.5, seed=s) for s in range(6)]
    return Dataset("crowd", "court", scenes, {"train": [0, 1, 2, 3], "val": [4], "test": [5]}, synthetic=True)


@pytest.mark.slow
def test_scaled_down_recipe_raises_the_deterministic_faithful_reward(tmp_path):
    """30k agent-steps of the recipe (buffer 3,000, 16/32 network, lr 1e-3) on four labels that overlap when left
    alone: the deterministic reward per label-decision on the train scenes rises by at least 0.3 (measured
    -0.56 -> -0.05 for seeds 0 and 1, about 25 s) and ends at least 0.3 above no management (-0.54)."""
    from rllabel.baselines.no_management import NoManagement

    ds = _crowd()
    cfg = train_config("nba", total_steps=30_000, num_envs=8, horizon=37, buffer_size=3000, minibatch=256,
                       eval_every=1, model=ModelConfig(embed=16, hidden=32), curriculum=((0.0, 4),), threads=1,
                       lr=1e-3, seed=0)
    train(ds, cfg, tmp_path, progress=False, tensorboard=False, log=lambda s: None)
    rows = list(csv.DictReader(open(tmp_path / "progress.csv")))
    rewards = [float(r["train_scenes/reward"]) for r in rows]
    no = method_score(ds, NoManagement(), faithful_config(config_for(ds)), [0, 1, 2, 3])["reward"]
    assert rewards[-1] >= rewards[0] + 0.3, rewards
    assert rewards[-1] >= no + 0.3, (rewards, no)
    # The logs carry the schedules and the critic's explained variance.
    assert float(rows[-1]["train/clip"]) < float(rows[0]["train/clip"]) and "train/explained_variance" in rows[0]
