"""Policy checkpoints: safe loading, clear errors for corrupt or mismatched files."""

from __future__ import annotations

import pytest
import torch

from rllabel.envs.config import env_config
from rllabel.errors import RLLabelError
from rllabel.models.policy import ModelConfig, load_policy, make_actor, policy_state


def _save(tmp_path, cfg=ModelConfig(embed=16, hidden=32), dims=(54, 13, 2)):
    actor = make_actor(*dims, cfg)
    path = tmp_path / "p.pt"
    torch.save(policy_state(actor, dims, cfg, "nba"), path)
    return path


def test_roundtrip(tmp_path):
    pol = load_policy(_save(tmp_path), env_config("nba"))
    assert pol.output == "action"


def test_missing_file(tmp_path):
    with pytest.raises(RLLabelError, match="does not exist"):
        load_policy(tmp_path / "nope.pt")


def test_corrupt_file(tmp_path):
    path = _save(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(RLLabelError, match="cannot be read"):
        load_policy(path)


def test_not_a_policy(tmp_path):
    path = tmp_path / "x.pt"
    torch.save({"hello": torch.zeros(2)}, path)
    with pytest.raises(RLLabelError, match="not an rllabel policy"):
        load_policy(path)


def test_mismatched_weights(tmp_path):
    path = _save(tmp_path)
    state = torch.load(path, weights_only=True)
    state["model"]["embed"] = 32  # declares a different size than its weights
    torch.save(state, path)
    with pytest.raises(RLLabelError, match="does not match"):
        load_policy(path)


def test_mismatched_observation(tmp_path):
    path = _save(tmp_path, dims=(40, 13, 2))
    with pytest.raises(RLLabelError, match="expects observations"):
        load_policy(path, env_config("nba"))


def test_training_checkpoint_given_as_a_policy_names_the_runs_policy_file(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    path = run / "checkpoint.pt"
    torch.save({"format": "rllabel-train-1", "actor": {}, "critic": {}, "step": 10}, path)
    with pytest.raises(RLLabelError, match=r"training checkpoint .*best\.pt"):
        load_policy(path)
