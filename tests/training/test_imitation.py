"""The one behaviour-cloning fit behind the warm start and the distillation: the same weights as before."""

from __future__ import annotations

import copy

import torch

from rllabel.experiments.distill import fit
from rllabel.models.policy import ModelConfig, make_actor, make_critic
from rllabel.training.imitation import fit_actor_critic

DIMS = (54, 13, 2)
SMALL = ModelConfig(embed=16, hidden=32)


def _data(n=300, seed=0):
    g = torch.Generator().manual_seed(seed)
    mask = torch.rand(n, 15, generator=g) > 0.3
    return {"own": torch.randn(n, DIMS[0], generator=g), "neighbours": torch.randn(n, 15, DIMS[1], generator=g),
            "neighbour_mask": mask, "return": torch.randn(n, generator=g) * 3 - 1,
            "target": torch.rand(n, 2, generator=g) * 2 - 1}


def _nets(seed=3):
    torch.manual_seed(seed)
    return make_actor(*DIMS, SMALL), make_critic(DIMS[0], DIMS[1], SMALL)


def _old_fit(actor, critic, data, updates, batch, seed):
    """The fit as the warm start and the distillation each wrote it before they shared one."""
    actor_net, critic_net = actor.module[0].module, critic.module
    params = list(actor_net.parameters()) + list(critic_net.parameters())
    opt = torch.optim.Adam(params, lr=1e-3)
    n = data["own"].shape[0]
    target = data["target"].clamp(-0.97, 0.97)
    ret = data["return"][:, None]
    ret_scale = float(ret.abs().mean()) + 1e-6
    gen = torch.Generator().manual_seed(seed)
    bc = vl = torch.zeros(())
    for _ in range(updates):
        idx = torch.randint(0, n, (min(batch, n),), generator=gen)
        loc, _ = actor_net(data["own"][idx], data["neighbours"][idx], data["neighbour_mask"][idx])
        bc = ((actor_net.mean_action(loc) - target[idx]) ** 2).mean()
        v = critic_net(data["own"][idx], data["neighbours"][idx], data["neighbour_mask"][idx])
        vl = (((v - ret[idx]) / ret_scale) ** 2).mean()
        opt.zero_grad()
        (bc + vl).backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
    return {"bc_mse": float(bc.detach()), "value_mse": float(vl.detach())}


def _same(a, b) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))


def test_the_shared_fit_gives_the_old_weights_bit_for_bit():
    data = _data()
    actor, critic = _nets()
    ref_actor, ref_critic = copy.deepcopy(actor), copy.deepcopy(critic)
    old = _old_fit(ref_actor, ref_critic, data, updates=10, batch=64, seed=5)
    lines = []
    new = fit_actor_critic(actor, critic, data, data["target"], 10, batch=64, seed=5, log=lines.append, name="warm start")
    assert _same(actor, ref_actor) and _same(critic, ref_critic)
    assert new == {**old, "updates": 10}
    assert len(lines) == 5 and lines[-1].startswith("warm start 10/10: action MSE ")


def test_the_distillation_fit_is_the_shared_one():
    data = _data(seed=1)
    actor, critic = _nets()
    ref_actor, ref_critic = copy.deepcopy(actor), copy.deepcopy(critic)
    old = _old_fit(ref_actor, ref_critic, data, updates=7, batch=128, seed=2)
    assert fit(actor, critic, data, 7, batch=128, seed=2) == {**old, "samples": 300}
    assert _same(actor, ref_actor) and _same(critic, ref_critic)
    untouched = copy.deepcopy(actor)
    assert fit(actor, critic, data, 0) == {"bc_mse": 0.0, "value_mse": 0.0, "samples": 300}
    assert _same(actor, untouched)


def test_the_fit_learns_the_demonstrated_action():
    data = _data(seed=4)
    data["target"] = torch.full_like(data["target"], 0.5)
    actor, critic = _nets()
    first = fit_actor_critic(actor, critic, data, data["target"], 1, batch=300)["bc_mse"]
    last = fit_actor_critic(actor, critic, data, data["target"], 150, batch=300)["bc_mse"]
    assert last < 0.1 * first
