"""A run folder loses nothing: atomic files, a torn config or progress row, signals, a run that never updated."""

from __future__ import annotations

import json
import os
import signal

import pytest

from rllabel.errors import RLLabelError
from rllabel.training.launch import TrainRequest, check_new_folder, clear_folder, plan_resume
from rllabel.training.run_folder import Interrupts, RunFolder, atomic_write_text


def _never_updated(path):
    """What a run killed during its first collection leaves: its configuration and an empty progress log."""
    from rllabel.training.config import train_config

    folder = RunFolder(path)
    folder.write_config({"dataset": "synthetic-court", "train": train_config("nba").to_dict(), "recipe_sets": []})
    folder.file("progress.csv").write_text("")
    return folder


@pytest.mark.parametrize("text", ["", '{"dataset": "nba", "tra', "[1, 2]", '{"dataset": "nba"}'])
def test_a_torn_or_empty_config_is_one_clear_error(tmp_path, text):
    (tmp_path / "config.json").write_text(text)
    (tmp_path / "checkpoint.pt").write_bytes(b"x")
    with pytest.raises(RLLabelError, match="config.json"):
        plan_resume(TrainRequest(resume=str(tmp_path)), log=lambda s: None)


def test_a_torn_config_from_the_command_line_is_one_line_and_exit_2(tmp_path, capsys):
    from rllabel.cli import main

    (tmp_path / "config.json").write_text('{"dataset": ')
    assert main(["train", "--resume", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "empty or truncated" in err[0] and "Traceback" not in err[0]


def test_an_interrupted_write_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "config.json"
    atomic_write_text(path, '{"a": 1}')

    def crash(src, dst):
        raise OSError("killed during the rename")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        atomic_write_text(path, '{"a": 2, "b": "a longer text that would be torn"}')
    assert json.loads(path.read_text()) == {"a": 1}


def test_a_torn_last_progress_row_is_dropped_on_resume(tmp_path):
    folder = RunFolder(tmp_path)
    (tmp_path / "progress.csv").write_text("step,iteration,train/reward\n100,1,-0.5\n200,2,-0.4\n300,3,-0")
    assert folder.repair_progress() == 2
    assert (tmp_path / "progress.csv").read_text() == "step,iteration,train/reward\n100,1,-0.5\n200,2,-0.4\n"
    (tmp_path / "progress.csv").write_text("step,iteration\n100,1\n200\n")  # a row cut short
    assert folder.repair_progress() == 1


def test_a_run_that_never_updated_gets_one_answer(tmp_path):
    """--resume starts it again from step 0; a new run there replaces it, saying so, without --force."""
    folder = _never_updated(tmp_path / "run")
    said = []
    dataset, cfg, text, sets, planned = plan_resume(TrainRequest(resume=str(folder.path)), log=said.append)
    assert planned.path == folder.path and dataset.name == "synthetic-court"
    check_new_folder(folder, force=False, log=said.append)
    clear_folder(folder, log=said.append)
    assert any("stopped before its first update" in s for s in said)
    assert not (folder.path / "config.json").exists()


def test_a_folder_with_a_checkpoint_needs_resume_or_force(tmp_path):
    folder = _never_updated(tmp_path / "run")
    folder.checkpoint.write_bytes(b"saved")
    with pytest.raises(RLLabelError, match="--resume .*--force"):
        check_new_folder(folder, force=False, log=lambda s: None)
    assert folder.checkpoint.read_bytes() == b"saved"
    check_new_folder(folder, force=True, log=lambda s: None)
    assert folder.checkpoint.read_bytes() == b"saved"  # nothing removed until every check has passed
    clear_folder(folder, log=lambda s: None)
    assert not folder.checkpoint.exists() and not (folder.path / "progress.csv").exists()


def test_force_with_a_bad_recipe_loses_nothing(tmp_path, capsys):
    from rllabel.cli import main

    folder = _never_updated(tmp_path / "run")
    folder.checkpoint.write_bytes(b"saved")
    assert main(["train", "--force", "--out", str(folder.path), "--set", "ppo.lr=fast"]) == 2
    assert folder.checkpoint.read_bytes() == b"saved" and (folder.path / "config.json").is_file()


def test_first_signal_during_an_update_waits_and_a_second_stops_at_once(capsys):
    before = signal.getsignal(signal.SIGINT)  # a background job's shell ignores SIGINT: restored as it was
    with Interrupts() as signals:
        os.kill(os.getpid(), signal.SIGINT)  # during an update: noted and said, not raised
        assert signals.requested
        assert "finishing this update" in capsys.readouterr().err
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
    assert "again: stopping at once" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is before


def test_a_signal_during_collection_stops_it_at_once(capsys):
    with Interrupts() as signals:
        signals.collecting = True
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
    assert "stopping the collection now; the last checkpoint stands" in capsys.readouterr().err
