"""The neighbour-attention encoder: permutation and padding invariance, no NaN without neighbours."""

from __future__ import annotations

import torch

from rllabel.models.encoder import NeighbourEncoder
from rllabel.models.policy import ModelConfig, make_actor, make_critic


def _inputs(n=5, k=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    own = torch.randn(n, 54, generator=g)
    nb = torch.randn(n, k, 13, generator=g)
    mask = torch.rand(n, k, generator=g) > 0.3
    return own, nb, mask


def test_invariant_to_neighbour_order():
    enc = NeighbourEncoder(54, 13, embed=32, hidden=64).eval()
    own, nb, mask = _inputs()
    perm = torch.randperm(nb.shape[1])
    a = enc(own, nb, mask)
    b = enc(own, nb[:, perm], mask[:, perm])
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


def test_invariant_to_padding():
    enc = NeighbourEncoder(54, 13, embed=32, hidden=64).eval()
    own, nb, mask = _inputs()
    a = enc(own, nb, mask)
    # Add padded neighbours with garbage features: nothing changes.
    pad = torch.randn(nb.shape[0], 4, 13) * 100
    b = enc(own, torch.cat([nb, pad], 1), torch.cat([mask, torch.zeros(nb.shape[0], 4, dtype=torch.bool)], 1))
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)
    # Changing a masked neighbour's features changes nothing either.
    nb2 = nb.clone()
    nb2[~mask] = 1e3
    torch.testing.assert_close(a, enc(own, nb2, mask), atol=1e-5, rtol=1e-5)


def test_no_neighbours_is_finite():
    enc = NeighbourEncoder(54, 13, embed=32, hidden=64)
    own, nb, _ = _inputs()
    out = enc(own, nb, torch.zeros(nb.shape[:2], dtype=torch.bool))
    assert torch.isfinite(out).all()


def test_leading_batch_dims_are_kept():
    enc = NeighbourEncoder(54, 13, embed=16, hidden=32)
    out = enc(torch.randn(2, 3, 4, 54), torch.randn(2, 3, 4, 7, 13), torch.ones(2, 3, 4, 7, dtype=torch.bool))
    assert out.shape == (2, 3, 4, 32)


def test_actor_and_critic_from_env_specs(small_scenes):
    from rllabel.envs.config import env_config
    from rllabel.envs.label_env import LabelPlacementEnv
    from rllabel.models.policy import dims_from_env

    env = LabelPlacementEnv(small_scenes, "court", env_config("nba"), num_envs=2)
    dims = dims_from_env(env)
    cfg = ModelConfig(embed=16, hidden=32)
    actor, critic = make_actor(*dims, cfg), make_critic(dims[0], dims[1], cfg)
    td = env.reset()
    actor(td)
    critic(td)
    a = td["agents", "action"]
    assert a.shape == (2, 4, 2) and (a.abs() <= 1).all()
    assert td["agents", "state_value"].shape == (2, 4, 1)
