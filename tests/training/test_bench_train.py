"""``rllabel bench train`` splits collection into the simulation, its observation and the actor's inference."""

from __future__ import annotations

import pytest

from rllabel.bench import bench_train, format_train
from rllabel.data.registry import load_dataset


def test_collection_split_adds_up():
    result = bench_train(load_dataset("synthetic-court"), workers=(1,), iterations=1, num_envs=4, horizon=8,
                         embed=8, hidden=16)
    row = result["rows"][0]
    assert row["simulation_s"] > 0 and row["observation_s"] > 0 and row["inference_s"] >= 0
    assert row["simulation_s"] + row["observation_s"] + row["inference_s"] == pytest.approx(row["collect_s"], rel=1e-6)
    text = format_train(result)
    assert "simulation / observation / inference" in text and text.splitlines()[-1].startswith("train_label_decisions_per_s:")
