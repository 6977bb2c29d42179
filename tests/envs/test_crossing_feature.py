"""The crossing feature: each neighbour says whether its leader line crosses the label's own."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from rllabel.envs.config import env_config
from rllabel.envs.factory import make_world
from rllabel.envs.observations import CROSSING_MARGIN
from rllabel.geometry.crossings import crossing_matrix
from rllabel.geometry.occlusion import SceneState, project_state
from tests.conftest import line_scene


def _crossing_cfg(**kw):
    cfg = env_config("nba", **kw)
    return replace(cfg, observation=replace(cfg.observation, crossing=True))


def test_the_crossing_value_is_the_metric_test_for_label_neighbours():
    scenes = [line_scene(8, seed=s) for s in range(3)]
    world = make_world(scenes, "court", _crossing_cfg(), seed=0)
    world.reset(scene_ids=np.arange(3))
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(20):  # random moves tangle the leader lines
        world.step(rng.uniform(-1, 1, (3, world.num_slots, 2)))
        obs = world.obs
        flag = obs.neighbours[..., -1]
        assert set(np.unique(flag)) <= {0.0, 1.0}
        is_object = obs.neighbours[..., 0] == 1.0
        assert not flag[is_object].any() and not flag[~obs.neighbour_mask].any()
        # Against the INT test itself: a label's crossing count bounds the flags of its neighbours, and equals
        # them when every other label is among its neighbours (8 labels, 15 neighbours).
        view = world.view()
        lab = np.concatenate([view.object_pos + view.offsets, np.full(view.present.shape + (1,), world.config.layout.label_height)], -1)
        proj = project_state(world.camera, SceneState(lab, view.object_pos, view.present), world.config.layout)
        counts = crossing_matrix(proj.label_tan, proj.object_tan, view.present, CROSSING_MARGIN).sum(-1)
        assert np.array_equal(flag.sum(-1)[view.present], counts[view.present])
        seen += int(counts.sum())
    assert seen > 0  # crossings happened, so the check compared something


def test_a_view_of_the_same_scene_without_the_feature_is_the_same_minus_the_last_value():
    scenes = [line_scene(6, seed=1)]
    a = make_world(scenes, "court", _crossing_cfg(), seed=0).reset(scene_ids=np.arange(1))
    b = make_world(scenes, "court", env_config("nba"), seed=0).reset(scene_ids=np.arange(1))
    assert a.neighbours.shape[-1] == b.neighbours.shape[-1] + 1
    assert np.array_equal(a.neighbours[..., :-1], b.neighbours)


def test_a_fine_tune_that_adds_the_feature_starts_from_the_policy_exactly(tmp_path):
    """``ppo.init_from`` a policy trained without the crossing value into a run with it: zero weights for the
    new input, so actor and critic give what they gave before whatever the new value is."""
    from rllabel.models.policy import ModelConfig, actor_net, make_actor, make_critic, policy_state
    from rllabel.training.config import train_config
    from rllabel.training.ppo import init_from_checkpoint

    model = ModelConfig(embed=16, hidden=32, input_norm=True)
    torch.manual_seed(0)
    old_actor, old_critic = make_actor(54, 13, 2, model), make_critic(54, 13, model)
    for net in (actor_net(old_actor), old_critic.module):  # non-trivial standardisation buffers
        net.encoder.set_input_norm(torch.rand(54), torch.rand(54) + 0.5, torch.rand(13), torch.rand(13) + 0.5)
    state = policy_state(old_actor, (54, 13, 2), model, "nba", {"env": env_config("nba").to_dict(),
                                                              "critic": old_critic.state_dict()})
    torch.save(state, tmp_path / "base.pt")
    cfg = replace(train_config("nba"), model=model, init_from=str(tmp_path / "base.pt"), crossing_feature=True)
    actor, critic = make_actor(54, 14, 2, model), make_critic(54, 14, model)
    logs = []
    init_from_checkpoint(actor, critic, cfg, (54, 14, 2), log=logs.append)
    assert "widened by 1" in logs[0]
    own, neigh = torch.randn(5, 54), torch.randn(5, 15, 14)
    mask = torch.rand(5, 15) > 0.3

    for new, old in ((actor_net(actor), actor_net(old_actor)), (critic.module, old_critic.module)):
        assert torch.allclose(new.encoder(own, neigh, mask), old.encoder(own, neigh[..., :13], mask), atol=1e-6)
    # Without the crossing value switched on, a checkpoint of other sizes is still refused.
    import pytest

    from rllabel.errors import RLLabelError

    with pytest.raises(RLLabelError, match="different model or observation"):
        init_from_checkpoint(actor, critic, replace(cfg, crossing_feature=False), (54, 14, 2), log=logs.append)


def test_leader_lines_that_share_an_end_never_cross_in_the_feature():
    """Two objects at one position (the NBA data has them): their leader lines meet at the object end, and the
    metric's test (margin 0) is decided by the sign of a rounding residue, so a feature built on it would differ
    between the environment and the runtime. With the feature's margin the value is 0 however the rounding goes;
    lines that really cross still do."""
    rng = np.random.default_rng(3)
    lab = rng.uniform(-0.5, 0.5, (200, 2, 2))
    obj = np.repeat(rng.uniform(-0.5, 0.5, (200, 1, 2)), 2, axis=1)  # both objects at one point
    jitter = lab + rng.normal(0.0, 1e-15, lab.shape)  # what another implementation's rounding does
    pres = np.ones((200, 2), bool)
    for labels in (lab, jitter):
        assert not crossing_matrix(labels, obj, pres, CROSSING_MARGIN).any()
    # A real crossing: an X of two lines far from touching.
    x_lab, x_obj = np.array([[[0.0, 0.0], [1.0, 0.0]]]), np.array([[[1.0, 1.0], [0.0, 1.0]]])
    assert crossing_matrix(x_lab, x_obj, np.ones((1, 2), bool), CROSSING_MARGIN)[0, 0, 1]
    assert crossing_matrix(x_lab, x_obj, np.ones((1, 2), bool))[0, 0, 1]  # the metric's test agrees there
