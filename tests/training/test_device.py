"""The PPO update on a chosen device: a tiny ``bench train`` on the CPU (always) and on CUDA (where there is one).

``pytest -m device`` selects these tests (``eval/gpu_check.sh`` runs them on a GPU machine).
"""

from __future__ import annotations

import pytest
import torch

from rllabel.bench import bench_train, count_flops, format_train, update_efficiency
from rllabel.data import load_dataset

DEVICES = ["cpu", "cuda"]


def _need(device: str) -> None:
    """Skip the CUDA case with its reason where torch sees no GPU (CI has none either: a skip, not a failure)."""
    if device == "cuda" and not torch.cuda.is_available():
        pytest.skip(f"no CUDA device: torch {torch.__version__} sees none (eval/gpu_check.sh runs this on a GPU)")


@pytest.mark.device
@pytest.mark.parametrize("device", DEVICES)
def test_tiny_bench_train_runs_on_the_device(device):
    """One PPO update of a tiny network through the trainer, and the update's yardstick, on ``device``."""
    _need(device)
    result = bench_train(load_dataset("synthetic-court"), workers=(1,), iterations=1, num_envs=2, horizon=8,
                         embed=16, hidden=32, minibatch=64, device=device, threads=1)
    row, eff = result["rows"][0], result["update_efficiency"]
    assert result["device"] == eff["device"] == device
    assert row["steps"] > 0 and row["update_s"] > 0 and row["label_decisions_per_s"] > 0
    assert (eff["embed"], eff["hidden"], eff["minibatch"]) == (16, 32, 64)
    assert eff["gflop"] > 0 and eff["step_ms"] > 0 and 0 < eff["update_flops_over_matmul"] < 10
    lines = format_train(result).splitlines()
    assert f"device: {device}" in lines[0] and "minibatch: 64" in lines[0]
    assert lines[-2].startswith("update_flops_over_matmul: ") and lines[-1].startswith("train_label_decisions_per_s: ")


@pytest.mark.device
@pytest.mark.parametrize("device", DEVICES)
def test_update_work_is_counted_and_grows_with_the_minibatch(device):
    """The counter gives a matmul's 2 m n k, and a minibatch step's work doubles with the minibatch (every
    product of the networks, weight gradients included, runs over the minibatch's rows)."""
    _need(device)
    a, b = torch.randn(8, 16, device=device), torch.randn(16, 4, device=device)
    assert count_flops(lambda: a @ b) == 2 * 8 * 16 * 4
    one = update_efficiency(16, 32, minibatch=64, threads=1, device=device, repeats=2)
    two = update_efficiency(16, 32, minibatch=128, threads=1, device=device, repeats=2)
    assert two["gflop"] == pytest.approx(2 * one["gflop"], rel=0.01)
    assert one["matmul_size"] ** 3 * 2 == pytest.approx(one["gflop"] * 1e9, rel=0.01)


def test_bench_train_refuses_bad_device_and_sizes_in_one_line(capsys):
    """``rllabel bench train`` names the bad option and exits 2 before any training."""
    from rllabel.cli import main

    bad = [["--minibatch", "0"], ["--embed", "0"], ["--embed", "18"], ["--threads", "0"]]
    if not torch.cuda.is_available():
        bad.append(["--device", "cuda"])
    for args in bad:
        assert main(["bench", "train", "--dataset", "synthetic-court", "--workers", "1", *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("rllabel: error: "), (args, err)
