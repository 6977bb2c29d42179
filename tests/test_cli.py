"""The command line's one-line errors for bad requests: nothing is touched, nothing hangs, exit status 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from rllabel.cli import main
from rllabel.models.policy import ModelConfig, make_actor, policy_state

ROOT = Path(__file__).resolve().parents[1]


def _run(*args, timeout=30):
    """The CLI in a subprocess (a hang is a failure: the timeout raises)."""
    return subprocess.run([sys.executable, "-m", "rllabel.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def _one_line_error(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0] and match in err[0], err
    return err[0]


@pytest.mark.parametrize("port", ["99999", "-5", "0"])
def test_view_refuses_a_bad_port_before_loading(port):
    r = _run("view", "--dataset", "synthetic-court", "--port", port)
    assert r.returncode == 2 and "--port" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("grid", ["1", "101", "many"])
def test_view_refuses_a_bad_heatmap_grid_in_one_line(grid, capsys):
    from rllabel.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["view", "--dataset", "synthetic-court", "--heatmap-grid", grid])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "--heatmap-grid" in err and "Traceback" not in err


@pytest.mark.parametrize("host", ["999.1.1.1", "example.invalid"])
def test_view_refuses_a_bad_host(host):
    r = _run("view", "--dataset", "synthetic-court", "--host", host)
    assert r.returncode == 2 and "--host" in r.stderr and "Traceback" not in r.stderr


def test_view_warns_when_serving_every_interface(capsys):
    from rllabel.cli import check_bind

    check_bind("0.0.0.0", 8080)
    assert "reachable from the network" in capsys.readouterr().err
    check_bind("127.0.0.1", 8080)
    assert capsys.readouterr().err == ""


def _fake_run(folder: Path, dataset="synthetic-court"):
    folder.mkdir(parents=True, exist_ok=True)
    files = {"checkpoint.pt": b"not a checkpoint", "best.pt": b"x", "progress.csv": b"step\n1\n",
             "config.json": ('{"dataset": "%s", "train": {}}' % dataset).encode()}
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return {name: (folder / name).read_bytes() for name in files}


def test_train_refuses_a_folder_that_holds_a_run(tmp_path, capsys):
    before = _fake_run(tmp_path / "run")
    line = _one_line_error(capsys, ["train", "--dataset", "synthetic-court", "--out", str(tmp_path / "run")], "--resume")
    assert "--force" in line
    assert {n: (tmp_path / "run" / n).read_bytes() for n in before} == before


def test_resume_refuses_another_data_set(tmp_path, capsys):
    before = _fake_run(tmp_path / "run", "synthetic-court")
    _one_line_error(capsys, ["train", "--resume", str(tmp_path / "run"), "--dataset", "synthetic-campus"], "trained on")
    assert {n: (tmp_path / "run" / n).read_bytes() for n in before} == before


def test_resume_with_a_corrupt_checkpoint_is_one_line_and_touches_nothing(tmp_path, capsys):
    before = _fake_run(tmp_path / "run")
    _one_line_error(capsys, ["train", "--resume", str(tmp_path / "run"), "--no-progress", "--threads", "1"],
                    "checkpoint")
    assert {n: (tmp_path / "run" / n).read_bytes() for n in before} == before


def test_output_paths_of_the_wrong_kind(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    _one_line_error(capsys, ["train", "--dataset", "synthetic-court", "--out", str(f)], "is a file")
    _one_line_error(capsys, ["eval", "--dataset", "synthetic-court", "--methods", "no", "--out", str(f)], "is a file")
    ckpt = tmp_path / "p.pt"
    torch.save(policy_state(make_actor(54, 13, 2, ModelConfig(embed=16, hidden=32)), (54, 13, 2),
                            ModelConfig(embed=16, hidden=32), "nba"), ckpt)
    _one_line_error(capsys, ["export", "--checkpoint", str(ckpt), "--out", str(tmp_path)], "is a folder")


def test_empty_and_unbuildable_and_non_finite_checkpoints(tmp_path, capsys):
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    for argv in (["eval", "--dataset", "synthetic-court", "--methods", f"rl={empty}"],
                 ["export", "--checkpoint", str(empty), "--out", str(tmp_path / "x.onnx")]):
        _one_line_error(capsys, argv, "empty")
    cfg = ModelConfig(embed=16, hidden=32)
    state = policy_state(make_actor(54, 13, 2, cfg), (54, 13, 2), cfg, "synthetic-court")
    state["model"] = {**state["model"], "embed": 999}
    torch.save(state, tmp_path / "big.pt")
    _one_line_error(capsys, ["eval", "--dataset", "synthetic-court", "--methods", f"rl={tmp_path / 'big.pt'}"],
                    "cannot be built")
    state = policy_state(make_actor(54, 13, 2, cfg), (54, 13, 2), cfg, "synthetic-court")
    state["actor"] = {k: (torch.full_like(v, float("nan")) if v.is_floating_point() else v) for k, v in state["actor"].items()}
    torch.save(state, tmp_path / "nan.pt")
    _one_line_error(capsys, ["eval", "--dataset", "synthetic-court", "--methods", f"rl={tmp_path / 'nan.pt'}"],
                    "non-finite")


def test_a_policy_of_the_other_profile_is_refused(tmp_path, capsys):
    cfg = ModelConfig(embed=16, hidden=32)
    torch.save(policy_state(make_actor(54, 13, 2, cfg), (54, 13, 2), cfg, "synthetic-campus"), tmp_path / "c.pt")
    _one_line_error(capsys, ["eval", "--dataset", "synthetic-court", "--methods", f"rl={tmp_path / 'c.pt'}"],
                    "cannot run on")


def test_a_reused_eval_folder_keeps_no_stale_rollouts(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["eval", "--dataset", "synthetic-court", "--split", "test", "--methods", "no,force", "--out", str(out)]) == 0
    assert (out / "rollouts" / "force").is_dir()
    (out / "notes.txt").write_text("mine")
    assert main(["eval", "--dataset", "synthetic-court", "--split", "test", "--methods", "no", "--out", str(out)]) == 0
    assert not (out / "rollouts" / "force").exists() and (out / "rollouts" / "no").is_dir()
    assert (out / "notes.txt").read_text() == "mine"  # only rllabel's own files are replaced


def test_eval_frame_reaches_the_task_of_every_method(tmp_path):
    """``--frame aim`` is the frame the evaluated task records (what the learned policies then observe through;
    the invariance itself is tested in tests/envs/test_observation_frame.py)."""
    import json

    import torch

    from rllabel.models.policy import ModelConfig, make_actor, policy_state

    cfg = ModelConfig(embed=8, hidden=16)
    torch.manual_seed(0)
    torch.save(policy_state(make_actor(54, 13, 2, cfg), (54, 13, 2), cfg, "synthetic-court"), tmp_path / "p.pt")
    out = tmp_path / "ev"
    assert main(["eval", "--dataset", "synthetic-court", "--split", "val", "--methods", f"rl={tmp_path / 'p.pt'}",
                 "--frame", "aim", "--yaw", "30", "--out", str(out)]) == 0
    task = json.loads((out / "metrics.json").read_text())["meta"]["config"]
    assert task["observation"]["frame"] == "aim" and task["yaw_range"] == [30.0, 30.0]


HEAVY = ("torch", "torchrl", "tensordict", "mujoco", "viser")
PROBE = """
import sys
from rllabel.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(sorted(m for m in {heavy!r} if m in sys.modules))
"""


@pytest.mark.parametrize("argv", [["--help"], ["train", "--help"], ["eval", "--help"], ["view", "--port", "99999"],
                                  ["train", "--device", "tpu"], ["eval", "--split", "nope"], ["eval", "--frame", "head"],
                                  ["train", "--set", "ppo.lr=fast", "--recipe", "nba"],
                                  ["view", "--host", "no.such.host.invalid"]])
def test_help_and_argument_errors_come_before_the_heavy_imports(argv):
    """``--help`` and one-line argument errors import no torch, TorchRL or MuJoCo (they took seconds to load)."""
    proc = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), *argv], capture_output=True, text=True,
                          timeout=120)
    assert proc.stdout.strip().splitlines()[-1] == "[]", (argv, proc.stdout[-500:], proc.stderr[-500:])
    assert "Traceback" not in proc.stderr
