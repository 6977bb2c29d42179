"""``rllabel eval``: the files it promises to write, a turned head, and clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rllabel.cli import main
from rllabel.data.registry import Dataset
from rllabel.errors import RLLabelError
from rllabel.evaluation.harness import evaluate, parse_methods
from tests.conftest import line_scene


def _dataset() -> Dataset:
    scenes = [line_scene(4, frames=51, spacing=0.7), line_scene(4, frames=51, spacing=1.0, seed=1)]
    return Dataset("tiny-court", "court", scenes, {"train": [], "val": [], "test": [0, 1]}, synthetic=True)


def test_eval_writes_the_contract_files(tmp_path):
    out = tmp_path / "ev"
    res = evaluate(_dataset(), "test", parse_methods("no,force"), str(out), log=lambda *_: None)
    meta = json.loads((out / "metrics.json").read_text())
    assert meta["scenes"] == [0, 1] and set(meta["methods"]) == {"no", "force"}
    for key in ("OCC", "OCC_labels", "OCC_objects", "OCC_own", "INT", "DIST_m", "DIST_pct", "OCC_ci95"):
        assert key in meta["methods"]["force"]
    assert (out / "per_scene.csv").read_text().count("\n") == 1 + 2 * 2
    with np.load(out / "rollouts" / "force" / "1.npz") as z:
        assert z["offsets"].shape == z["object_pos"].shape
    assert res["methods"]["no"]["OCC"] > res["methods"]["force"]["OCC"]


def test_a_turned_head_changes_the_camera_not_what_fixed_labels_occlude(tmp_path):
    """Turning the head about the eye rotates every ray and leader line alike: with labels that do not
    react (no management) OCC and INT are unchanged, while the recorded camera is turned."""
    ds = _dataset()
    straight = evaluate(ds, "test", parse_methods("no"), str(tmp_path / "a"), log=lambda *_: None)
    turned = evaluate(ds, "test", parse_methods("no"), str(tmp_path / "b"), log=lambda *_: None, yaw=15.0)
    for key in ("OCC", "INT"):
        assert turned["methods"]["no"][key] == pytest.approx(straight["methods"]["no"][key], abs=1e-9)
    with np.load(tmp_path / "a" / "rollouts" / "no" / "0.npz") as a, np.load(tmp_path / "b" / "rollouts" / "no" / "0.npz") as b:
        assert np.allclose(a["cam_pos"], b["cam_pos"]) and not np.allclose(a["cam_rot"], b["cam_rot"])


def test_bad_method_names():
    for spec, message in [("no,teleport", "unknown method"), ("no,no", "unique"), ("", "no methods")]:
        with pytest.raises(RLLabelError, match=message):
            parse_methods(spec)


def test_cli_unknown_split_scene_data(capsys, tmp_path):
    assert main(["eval", "--dataset", str(tmp_path / "missing.csv"), "--methods", "no"]) == 2
    assert capsys.readouterr().err.strip().startswith("rllabel: error:")


def _tree(folder):
    """Every file's bytes and every folder under ``folder`` (what a failed evaluation must leave untouched)."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else "dir") for p in sorted(folder.rglob("*"))}


@pytest.fixture
def earlier(tmp_path):
    """An --out folder holding a real earlier evaluation (method no) and a file of the user's."""
    out = tmp_path / "ev"
    evaluate(_dataset(), "test", parse_methods("no"), str(out), log=lambda *_: None)
    (out / "notes.txt").write_text("mine")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(np.random.default_rng(0).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    return out, bad, _tree(out), sorted(p.name for p in tmp_path.iterdir())


@pytest.mark.parametrize("spec", ["rl={bad}", "no,rl={bad}", "no,force,best=rl:{bad}", "no,authors={bad}"])
def test_a_bad_method_leaves_the_earlier_evaluation_as_it_was(earlier, spec):
    """The earlier metrics.json, per_scene.csv, table.md and rollouts/ used to be deleted before the
    checkpoint was read (and `no,rl=BAD.pt` left rollouts/no/ without metrics)."""
    out, bad, before, siblings = earlier
    with pytest.raises(RLLabelError, match=r"bad\.pt"):
        evaluate(_dataset(), "test", parse_methods(spec.format(bad=bad)), str(out), log=lambda *_: None)
    assert _tree(out) == before
    assert sorted(p.name for p in out.parent.iterdir()) == siblings  # no temporary folder left beside it


@pytest.mark.parametrize("where", ["record", "save_rollout", "scene_metrics"])
def test_an_error_during_a_rollout_leaves_the_earlier_evaluation_as_it_was(earlier, monkeypatch, where):
    """The second method's simulation, or the second scene's rollout file or metrics, raises mid-way."""
    import rllabel.evaluation.harness as harness

    out, _, before, siblings = earlier
    real, calls = getattr(harness, where), []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError(f"{where} failed mid-way")
        return real(*args, **kwargs)

    monkeypatch.setattr(harness, where, flaky)
    with pytest.raises(RuntimeError, match="mid-way"):
        evaluate(_dataset(), "test", parse_methods("force,no"), str(out), log=lambda *_: None)
    assert len(calls) == 2 and _tree(out) == before
    assert sorted(p.name for p in out.parent.iterdir()) == siblings


def test_a_failed_run_creates_no_out_folder(tmp_path, earlier):
    _, bad, _, _ = earlier
    target = tmp_path / "new" / "deeper" / "ev"
    with pytest.raises(RLLabelError, match="not a rllabel checkpoint"):
        evaluate(_dataset(), "test", parse_methods(f"no,rl={bad}"), str(target), log=lambda *_: None)
    assert not (tmp_path / "new").exists()


def test_a_successful_run_replaces_only_the_earlier_evaluation(earlier):
    out, _, before, siblings = earlier
    mode = out.stat().st_mode
    evaluate(_dataset(), "test", parse_methods("force"), str(out), log=lambda *_: None)
    after = _tree(out)
    assert after["notes.txt"] == b"mine" and "rollouts/force/1.npz" in after and "rollouts/no" not in after
    assert set(json.loads(after["metrics.json"])["methods"]) == {"force"} and out.stat().st_mode == mode
    assert sorted(p.name for p in out.parent.iterdir()) == siblings


def test_cli_eval_with_a_bad_checkpoint_is_one_line_and_touches_nothing(earlier, capsys):
    out, bad, before, _ = earlier
    assert main(["eval", "--dataset", "synthetic-court", "--methods", f"no,rl={bad}", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"rllabel: error: not a rllabel checkpoint: {bad}"), err
    assert _tree(out) == before


@pytest.mark.parametrize("spec,message", [("../up=rl:a.pt", "cannot name a rollouts/ folder"),
                                          (".hidden=rl:a.pt", "cannot name"), ("rl=", "names no checkpoint"),
                                          ("best=rl: ", "names no checkpoint")])
def test_method_names_must_be_folder_names_and_rl_needs_a_file(spec, message):
    with pytest.raises(RLLabelError, match=message):
        parse_methods(spec)


def test_an_out_folder_given_through_a_link_is_replaced_in_place(earlier, tmp_path):
    out, _, _, _ = earlier
    link = tmp_path / "link"
    link.symlink_to(out, target_is_directory=True)
    evaluate(_dataset(), "test", parse_methods("force"), str(link), log=lambda *_: None)
    assert link.is_symlink() and (out / "rollouts" / "force" / "0.npz").is_file() and (out / "notes.txt").is_file()
