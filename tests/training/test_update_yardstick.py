"""The update's yardstick (``rllabel bench train``'s ``update_flops_over_matmul``): what it times and counts,
not how fast (timings are the machine's)."""

from __future__ import annotations

import math

import pytest
import torch

from rllabel.bench import count_flops, interleaved_times, ppo_update_parts, synthetic_samples, update_efficiency


class _Clock:
    """A clock that only moves when the timed functions move it: deterministic windows."""

    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_interleaved_times_warm_up_then_alternate_with_reference_windows():
    clock, calls = _Clock(), []

    def step(i):
        calls.append(("step", i))
        clock.t += 3.0

    def reference():
        calls.append(("reference", None))
        clock.t += 1.0

    trace = []
    step_s, ref_s = interleaved_times(step, reference, reference_calls=3, repeats=4, warmup=2, clock=clock,
                                      threads=torch.get_num_threads(), trace=trace)
    # Two untimed warm-up pairs, then four timed ones, in the same alternation (a reference window: 3 calls).
    window = ["step", "reference", "reference", "reference"]
    assert [what for what, _ in calls] == window * (2 + 4)
    assert [i for what, i in calls if what == "step"] == [0, 1, 2, 3, 4, 5]
    assert trace == ["step", "reference"] * 4
    # The reference's time is per call (its window divided by the calls).
    assert step_s == [3.0] * 4 and ref_s == [1.0] * 4


def test_interleaved_times_stops_at_the_time_limit_after_the_minimum_and_checks_threads():
    step_s, ref_s = interleaved_times(lambda i: None, lambda: None, repeats=50, min_repeats=3, warmup=0,
                                      time_limit_s=0.0)
    assert len(step_s) == len(ref_s) == 3
    with pytest.raises(RuntimeError, match="threads"):
        interleaved_times(lambda i: None, lambda: None, repeats=2, warmup=0,
                          threads=torch.get_num_threads() + 1)


def test_update_efficiency_counts_the_step_and_times_it_interleaved():
    threads_before = torch.get_num_threads()
    trace = []
    eff = update_efficiency(16, 32, minibatch=64, threads=1, repeats=6, time_limit_s=1.0, trace=trace)
    assert torch.get_num_threads() == threads_before
    ratio = eff["update_flops_over_matmul"]
    assert ratio > 0 and math.isfinite(ratio)
    assert eff["repeats"] >= 5 and trace == ["step", "reference"] * eff["repeats"]
    assert eff["clock"] == "cpu" and eff["threads"] == 1 and eff["matmul_calls_per_window"] >= 1
    # The work is FlopCounterMode's count of one minibatch step of that network (forward, backward, Adam).
    torch.set_num_threads(1)
    try:
        torch.manual_seed(0)
        actor, _, loss, optim = ppo_update_parts(16, 32)
        samples = synthetic_samples(actor, 64)

        def step():
            lv = loss(samples)
            optim.zero_grad()
            (lv["loss_objective"] + lv["loss_critic"] + lv["loss_entropy"]).backward()
            optim.step()

        flops = count_flops(step)
    finally:
        torch.set_num_threads(threads_before)
    assert eff["flops"] == flops and eff["gflop"] == pytest.approx(flops / 1e9)
    # The reference matmul has the same work, to the rounding of its side.
    assert 2 * eff["matmul_size"] ** 3 == pytest.approx(flops, rel=0.01)
    # Both are reported at the same clock: the ratio is the two rates' quotient.
    assert ratio == pytest.approx((flops / eff["step_ms"]) / (2 * eff["matmul_size"] ** 3 / eff["matmul_ms"]))
