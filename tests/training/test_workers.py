"""Collection in several processes: a short run whose batches come from two TorchRL collector workers."""

from __future__ import annotations

import csv

import pytest
import torch

from rllabel.data import load_dataset
from rllabel.envs.config import env_config
from rllabel.errors import RLLabelError
from rllabel.models.policy import ModelConfig, load_policy
from rllabel.training.config import train_config
from rllabel.training.ppo import train

TINY = ModelConfig(embed=16, hidden=32)
LABELS = 10
"""Every synthetic-court scene shows its 10 objects all the time, so a collection's agent-steps are known."""


def _config(**kw):
    """Two updates of 4 scenes x 8 decisions, every label controlled; validation only after the last update."""
    base = dict(total_steps=2 * 4 * 8 * LABELS, num_envs=4, horizon=8, buffer_size=0, minibatch=128,
                eval_every=10 ** 9, model=TINY, curriculum=((0.0, LABELS),), threads=1, workers=2)
    base.update(kw)
    return train_config("nba", **base)


def test_two_workers_train_end_to_end(tmp_path):
    """Each update learns from both workers' scenes (2 x 2 scenes x 8 decisions x 10 labels), the log and the
    checkpoints follow the run, and the trained policy loads and has moved from its initial log-std."""
    ds = load_dataset("synthetic-court")
    summary = train(ds, _config(), tmp_path, progress=False, tensorboard=False, log=lambda s: None)
    per_update = 4 * 8 * LABELS  # one worker's half alone would give 160
    assert summary["iterations"] == 2 and summary["steps"] == 2 * per_update
    rows = list(csv.DictReader(open(tmp_path / "progress.csv")))
    assert [int(r["step"]) for r in rows] == [per_update, 2 * per_update]
    assert rows[0]["val/OCC"] == "" and float(rows[1]["val/OCC"]) >= 0  # validation after the last update only
    assert all(float(r["time/collect_s"]) > 0 and float(r["time/update_s"]) > 0 for r in rows)
    saved = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert saved["step"] == summary["steps"] and saved["iteration"] == 2
    best = torch.load(tmp_path / "best.pt", weights_only=True)
    assert best["train"]["step"] == summary["steps"]
    log_std = next(v for k, v in best["actor"].items() if k.endswith("log_std"))
    assert not torch.equal(log_std, torch.full_like(log_std, TINY.init_log_std)), "no PPO step reached the actor"
    assert all(float(r["train/loss_objective"]) != 0.0 for r in rows)
    load_policy(tmp_path / "best.pt", env_config("nba"))


def test_workers_need_a_fixed_label_count_and_an_even_split(tmp_path):
    """Worker processes cannot follow the curriculum, and split the scenes evenly: each is refused in one line."""
    ds = load_dataset("synthetic-court")
    with pytest.raises(RLLabelError, match="cannot follow the curriculum"):
        train(ds, _config(curriculum=((0.0, 3), (0.5, 10))), tmp_path / "a", progress=False, tensorboard=False)
    with pytest.raises(RLLabelError, match="must be a multiple of"):
        train(ds, _config(num_envs=3), tmp_path / "b", progress=False, tensorboard=False)
