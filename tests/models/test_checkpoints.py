"""Policy checkpoints: safe loading, clear errors for corrupt or mismatched files."""

from __future__ import annotations

import re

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


def _random_bytes(path, seed=0, size=4096):
    import numpy as np

    path.write_bytes(np.random.default_rng(seed).integers(0, 256, size, dtype=np.uint8).tobytes())
    return path


def test_random_bytes_are_one_short_line_that_says_not_a_checkpoint(tmp_path):
    """PyTorch's own weights-only message is paragraphs long; the user gets the file and a short reason."""
    for seed in range(20):
        path = _random_bytes(tmp_path / f"r{seed}.pt", seed)
        with pytest.raises(RLLabelError) as err:
            load_policy(path)
        text = str(err.value)
        assert text.startswith(f"not a rllabel checkpoint: {path} (") and text.endswith(")"), text
        assert "\n" not in text and len(text) < len(str(path)) + 140 and "weights_only" not in text, text


def test_pickled_objects_and_truncated_archives_name_the_reason(tmp_path):
    import datetime

    obj = tmp_path / "obj.pt"
    torch.save({"when": datetime.datetime(2020, 1, 1)}, obj)
    with pytest.raises(RLLabelError, match=r"^not a rllabel checkpoint: .*obj\.pt \(.*pickled datetime\.datetime"):
        load_policy(obj)
    cut = _save(tmp_path)
    cut.write_bytes(cut.read_bytes()[:300])
    with pytest.raises(RLLabelError, match=r"^not a rllabel checkpoint: .*p\.pt \(.*damaged or truncated"):
        load_policy(cut)


@pytest.mark.parametrize("command", ["eval", "export", "resume"])
def test_every_command_that_reads_a_checkpoint_gives_the_same_line(tmp_path, capsys, command):
    from rllabel.cli import main

    bad = _random_bytes(tmp_path / "bad.pt")
    run = tmp_path / "run"
    if command == "resume":
        run.mkdir()
        bad = _random_bytes(run / "checkpoint.pt")
        (run / "config.json").write_text('{"dataset": "synthetic-court", "train": {}}')
    argv = {"eval": ["eval", "--dataset", "synthetic-court", "--methods", f"rl={bad}"],
            "export": ["export", "--checkpoint", str(bad), "--out", str(tmp_path / "x.onnx")],
            "resume": ["train", "--resume", str(run), "--no-progress", "--threads", "1"]}[command]
    assert main(argv) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("rllabel: error:")]
    assert "Traceback" not in err and len(errors) == 1, err
    assert errors[0].startswith(f"rllabel: error: not a rllabel checkpoint: {bad} (") and errors[0].endswith(")"), err


def test_training_from_an_unreadable_policy_gives_the_same_line(tmp_path):
    """Training's starting policy (``init_from``) is read by the same loader."""
    from types import SimpleNamespace

    from rllabel.training.ppo import init_from_checkpoint

    bad = _random_bytes(tmp_path / "bad.pt")
    cfg = SimpleNamespace(init_from=str(bad), model=ModelConfig(embed=16, hidden=32))
    with pytest.raises(RLLabelError, match=rf"^not a rllabel checkpoint: {re.escape(str(bad))} \(cannot be read"):
        init_from_checkpoint(None, None, cfg, (54, 13, 2), log=lambda s: None)
