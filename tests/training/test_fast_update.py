"""The plain-tensor PPO loss gives ClipPPOLoss's numbers and gradients, bit for bit, for rllabel's recipe."""

from __future__ import annotations

import pytest
import torch
from torchrl.objectives import ClipPPOLoss

from rllabel.bench import synthetic_samples
from rllabel.models.policy import ModelConfig, make_actor, make_critic
from rllabel.training import fast_update
from rllabel.training.advantages import KEYS

CFG = ModelConfig(embed=16, hidden=32, input_norm=True)


@pytest.fixture(autouse=True)
def one_thread():
    """Tiny networks: one thread, so that a busy machine's other processes do not stall them."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _parts(clip_value=None, loss_type="l2", per_component=True, seed=0):
    torch.manual_seed(seed)
    actor = make_actor(54, 14, 2, CFG, per_component_log_prob=per_component)
    critic = make_critic(54, 14, CFG)
    loss = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.001, critic_coeff=0.5,
                       loss_critic_type=loss_type, clip_value=clip_value, normalize_advantage=False)
    loss.set_keys(**KEYS)
    samples = synthetic_samples(actor, 300, seed=seed)
    # Behaviour log-probabilities moved off the current policy, so that ratios fall outside the clip range too.
    g = torch.Generator().manual_seed(seed)
    old = samples.get(fast_update.LOG_PROB)
    samples.set(fast_update.LOG_PROB, old + 0.3 * torch.randn(old.shape, generator=g))
    return loss, samples


def _losses_and_grads(loss, compute):
    params = list(loss.parameters())
    for p in params:
        p.grad = None
    lv = compute()
    (lv["loss_objective"] + lv["loss_critic"] + lv["loss_entropy"]).backward()
    return [lv[k].detach() for k in fast_update.LOSS_TERMS], [p.grad.clone() for p in params]


@pytest.mark.parametrize("clip_value,loss_type", [(None, "l2"), (0.2, "l2"), (None, "smooth_l1")])
def test_plain_loss_matches_clipppo_bit_for_bit(clip_value, loss_type):
    loss, samples = _parts(clip_value, loss_type)
    assert fast_update.supports(loss)
    loss.clip_epsilon.fill_(0.15)  # a schedule's value set on the module reaches both
    loss.entropy_coeff.fill_(0.003)
    ref_terms, ref_grads = _losses_and_grads(loss, lambda: loss(samples))
    terms, grads = _losses_and_grads(loss, lambda: fast_update.clipped_ppo_loss(loss, fast_update.buffer_tensors(samples)))
    assert all(torch.equal(a, b) for a, b in zip(ref_terms, terms)), (ref_terms, terms)
    assert len(grads) == len(ref_grads) and all(torch.equal(a, b) for a, b in zip(ref_grads, grads))


def test_joint_ratio_and_advantage_normalisation_are_left_to_clipppo():
    loss, _ = _parts(per_component=False)
    assert not fast_update.supports(loss)
    actor, critic = loss.actor_network, loss.critic_network
    assert not fast_update.supports(ClipPPOLoss(actor, critic, normalize_advantage=True))


def test_epochs_of_plain_steps_train_as_the_trainer_loop_does():
    """The same shuffles and steps as the trainer's loop with ClipPPOLoss: identical weights afterwards."""
    results = []
    for plain in (False, True):
        loss, samples = _parts(seed=1)
        optim = torch.optim.Adam(loss.parameters(), lr=1e-3)
        torch.manual_seed(7)
        if plain:
            stats = fast_update.ppo_epochs(loss, optim, samples, epochs=2, minibatch=128)
        else:
            stats = {"updates": 0}
            for _ in range(2):
                perm = torch.randperm(samples.shape[0])
                for s in range(0, samples.shape[0], 128):
                    lv = loss(samples[perm[s:s + 128]])
                    optim.zero_grad()
                    (lv["loss_objective"] + lv["loss_critic"] + lv["loss_entropy"]).backward()
                    optim.step()
                    stats["updates"] += 1
        results.append((stats["updates"], [p.detach().clone() for p in loss.parameters()]))
    assert results[0][0] == results[1][0] == 6
    assert all(torch.equal(a, b) for a, b in zip(results[0][1], results[1][1]))
