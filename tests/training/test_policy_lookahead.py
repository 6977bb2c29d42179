"""The look-ahead planner over a learned policy (``lookahead-rl``): its gains are measured return differences
of the actor's branches, it falls back on the actor where no change helps, and it is a method of
``rllabel eval`` that takes a policy file."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

import rllabel.experiments.register  # noqa: F401  (registers lookahead-rl)
from rllabel.envs.config import env_config
from rllabel.envs.factory import make_world
from rllabel.errors import RLLabelError
from rllabel.evaluation.harness import evaluate, parse_methods
from rllabel.experiments.lookahead import TeacherConfig
from rllabel.experiments.policy_lookahead import PolicyLookahead
from rllabel.resources import shipped_policy
from tests.training.test_train import crowd

NBA_POLICY = str(shipped_policy("nba"))


def _planner(config: TeacherConfig, critic_weight: float = 1.0) -> tuple[PolicyLookahead, object]:
    planner = PolicyLookahead(NBA_POLICY, env_config("nba"), "nba", config, critic_weight=critic_weight)
    return planner, replace(env_config("nba"), **planner.env_overrides)


def test_gains_are_the_discounted_return_differences_of_the_actor_branches():
    torch.set_num_threads(1)
    ds = crowd()
    planner, cfg = _planner(TeacherConfig(horizon=3, prediction="recorded"))
    world = make_world(ds.scenes[:2], "court", cfg)
    world.reset(scene_ids=np.arange(2))
    planner.bind(world)
    actions, gain = planner.plan()
    base = planner.act(world.obs)
    assert actions.shape == (2, world.num_slots, 2) and (gain >= 0).all() and (gain > 0).any()
    np.testing.assert_array_equal(actions[gain == 0], base[gain == 0])  # no gain: the actor's own action
    # Replaying the chosen change of one label (everyone else, and everyone after, on the actor) in a fresh
    # world with the planner's reward gives the claimed gain: discounted rewards plus the critic at the horizon.
    b, i = np.argwhere(gain > 0)[0]
    priced = replace(cfg, reward=replace(cfg.reward, offset_path_penalty=planner.config.path_penalty))
    returns = []
    for deviate in (False, True):
        probe = make_world(ds.scenes[:2], "court", priced)
        probe.reset(scene_ids=np.arange(2))
        a = planner.act(probe.obs)
        if deviate:
            a[b, i] = actions[b, i]
        total, disc = 0.0, 1.0
        for _ in range(3):
            total += disc * probe.step(a).reward[b].sum()
            disc *= planner.gamma
            a = planner.act(probe.obs)
        total += disc * (planner.values(probe.obs) * probe.obs.agent_mask)[b].sum()
        returns.append(total)
    assert returns[1] - returns[0] == pytest.approx(gain[b, i], rel=1e-5, abs=1e-6)


def test_it_is_an_eval_method_that_takes_a_policy_file(tmp_path):
    torch.set_num_threads(1)
    assert parse_methods(f"lookahead-rl={NBA_POLICY},p=lookahead-rl-nocritic:{NBA_POLICY}") == [
        ("lookahead-rl", "lookahead-rl", NBA_POLICY), ("p", "lookahead-rl-nocritic", NBA_POLICY)]
    with pytest.raises(RLLabelError, match="lookahead-rl=CKPT"):
        parse_methods("lookahead-rl")
    ds = crowd(frames=31)
    result = evaluate(ds, "test", parse_methods(f"rl={NBA_POLICY},lookahead-rl={NBA_POLICY}"), str(tmp_path))
    for name in ("rl", "lookahead-rl"):
        m = result["methods"][name]
        assert np.isfinite([m["OCC"], m["INT"], m["DIST_m"]]).all()
    assert (tmp_path / "rollouts" / "lookahead-rl").is_dir()


def test_a_policy_file_without_a_critic_is_refused_with_a_clear_error(tmp_path):
    state = torch.load(NBA_POLICY, weights_only=True)
    del state["critic"]
    torch.save(state, tmp_path / "actor-only.pt")
    with pytest.raises(RLLabelError, match="holds no critic"):
        PolicyLookahead(tmp_path / "actor-only.pt", env_config("nba"), "nba")
    PolicyLookahead(tmp_path / "actor-only.pt", env_config("nba"), "nba", critic_weight=0.0)  # needs none
