"""``--init-from``: PPO starts from a given policy's weights, and a mismatched file is refused clearly."""

from __future__ import annotations

import pytest
import torch

from rllabel.errors import RLLabelError
from rllabel.models.policy import ModelConfig, make_actor, make_critic, policy_state
from rllabel.training.config import TrainConfig
from rllabel.training.ppo import init_from_checkpoint

DIMS = (54, 13, 2)
SMALL = ModelConfig(embed=16, hidden=32)


def _saved(tmp_path, model=SMALL, critic=True):
    torch.manual_seed(1)
    actor, crit = make_actor(*DIMS, model), make_critic(DIMS[0], DIMS[1], model)
    extra = {"critic": crit.state_dict()} if critic else {}
    path = tmp_path / "best.pt"
    torch.save(policy_state(actor, DIMS, model, "nba", extra), path)
    return path, actor, crit


def test_the_fresh_networks_take_the_checkpoint_weights(tmp_path):
    path, src_actor, src_critic = _saved(tmp_path)
    torch.manual_seed(2)
    actor, critic = make_actor(*DIMS, SMALL), make_critic(DIMS[0], DIMS[1], SMALL)
    assert not all(torch.equal(a, b) for a, b in zip(actor.state_dict().values(), src_actor.state_dict().values()))
    init_from_checkpoint(actor, critic, TrainConfig(init_from=str(path), model=SMALL), DIMS, log=lambda s: None)
    for a, b in zip(actor.state_dict().values(), src_actor.state_dict().values()):
        assert torch.equal(a, b)
    for a, b in zip(critic.state_dict().values(), src_critic.state_dict().values()):
        assert torch.equal(a, b)


def test_a_checkpoint_of_another_size_is_refused(tmp_path):
    path, _, _ = _saved(tmp_path, model=ModelConfig(embed=32, hidden=64))
    actor, critic = make_actor(*DIMS, SMALL), make_critic(DIMS[0], DIMS[1], SMALL)
    with pytest.raises(RLLabelError, match="different model"):
        init_from_checkpoint(actor, critic, TrainConfig(init_from=str(path), model=SMALL), DIMS)
