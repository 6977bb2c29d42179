"""Training: a smoke run, resume after an interruption, the CLI, and a short run that must learn."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch

from rllabel.data.registry import Dataset
from rllabel.envs.config import env_config
from rllabel.evaluation.quick import run_quick
from rllabel.envs.factory import make_world
from rllabel.models.policy import ModelConfig, load_policy
from rllabel.training.config import train_config
from rllabel.training.ppo import train
from tests.conftest import line_scene

TINY = ModelConfig(embed=16, hidden=32)


def crowd(frames=76, n_scenes=6):
    """Four objects in a row, 0.8 m apart: their 0.9 m wide labels overlap unless moved."""
    scenes = [line_scene(4, frames=frames, spacing=0.8, speed=0.5, seed=s) for s in range(n_scenes)]
    return Dataset("crowd", "court", scenes, {"train": [0, 1, 2, 3], "val": [4], "test": [5]}, synthetic=True)


def _tiny(**kw):
    base = dict(total_steps=2 * 4 * 15 * 4, num_envs=4, horizon=15, buffer_size=0, minibatch=128, eval_every=1, model=TINY,
                curriculum=((0.0, 4),), threads=1)
    base.update(kw)
    return train_config("nba", **base)


def test_smoke_run_writes_logs_and_checkpoints(tmp_path):
    summary = train(crowd(), _tiny(), tmp_path, progress=False, tensorboard=False)
    assert summary["iterations"] == 2
    rows = list(csv.DictReader(open(tmp_path / "progress.csv")))
    assert len(rows) == 2 and "val/OCC" in rows[0] and rows[0]["val/OCC"] != ""
    assert (tmp_path / "checkpoint.pt").is_file() and (tmp_path / "best.pt").is_file()
    state = torch.load(tmp_path / "best.pt", weights_only=True)
    assert state["dataset"] == "crowd"
    load_policy(tmp_path / "best.pt", env_config("nba"))


def test_resume_continues_from_the_saved_step(tmp_path):
    ds = crowd()
    first = train(ds, _tiny(), tmp_path, progress=False, tensorboard=False)
    saved = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert saved["step"] == first["steps"]
    more = train(ds, _tiny(total_steps=first["steps"] * 2), tmp_path, resume=True, progress=False, tensorboard=False)
    assert more["steps"] > first["steps"] and more["iterations"] == first["iterations"] + 2
    rows = list(csv.DictReader(open(tmp_path / "progress.csv")))
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3, 4]


def test_dist_pricing_switched_on_late_reaches_the_training_reward_from_its_step(tmp_path):
    """A resumed run may add the late reward variants (either DIST pricing, the crossing weight) from its
    checkpoint's step on (never before it, so the record stays true); until ``offset_path_penalty_from`` the
    training reward is the paper's."""
    import shutil

    from rllabel.errors import RLLabelError

    ds = crowd()
    first = train(ds, _tiny(), tmp_path / "a", progress=False, tensorboard=False)
    at = first["steps"]
    for name in ("priced", "metric", "later"):
        shutil.copytree(tmp_path / "a", tmp_path / name)
    with pytest.raises(RLLabelError, match=f"--path-penalty-from {at}"):
        train(ds, _tiny(total_steps=at * 2, offset_path_penalty=1.0, offset_path_penalty_from=at - 1),
              tmp_path / "priced", resume=True, progress=False, tensorboard=False)
    train(ds, _tiny(total_steps=at * 2), tmp_path / "a", resume=True, progress=False, tensorboard=False)
    train(ds, _tiny(total_steps=at * 2, offset_path_penalty=1.0, offset_path_penalty_from=at),
          tmp_path / "priced", resume=True, progress=False, tensorboard=False)
    train(ds, _tiny(total_steps=at * 2, label_path_penalty=1.0, crossing_weight=3.0, offset_path_penalty_from=at),
          tmp_path / "metric", resume=True, progress=False, tensorboard=False)
    train(ds, _tiny(total_steps=at * 2, offset_path_penalty=1.0, label_path_penalty=1.0, crossing_weight=3.0,
                    offset_path_penalty_from=at * 10),
          tmp_path / "later", resume=True, progress=False, tensorboard=False)

    def third_reward(name):  # the first collection after the resume: the same policy and random state in all
        return float(list(csv.DictReader(open(tmp_path / name / "progress.csv")))[2]["train/reward"])

    assert third_reward("priced") < third_reward("a") - 1e-4
    assert third_reward("metric") < third_reward("a") - 1e-4
    assert third_reward("later") == pytest.approx(third_reward("a"), abs=1e-9)
    saved = torch.load(tmp_path / "priced" / "checkpoint.pt", weights_only=True)["train_config"]
    assert saved["phases"] == [{"at_step": at, "at_fraction": None, "reward": {"offset_path_penalty": 1.0},
                                "schedule_steps": 0}]
    recorded = json.loads((tmp_path / "priced" / "config.json").read_text())["train"]
    assert recorded["phases"] == saved["phases"] and recorded["reward"] == {}
    saved = torch.load(tmp_path / "metric" / "checkpoint.pt", weights_only=True)["train_config"]
    assert saved["phases"][0]["reward"] == pytest.approx({"label_path_penalty": 1.0, "crossing_penalty": 0.3})


def test_occlusion_weight_changes_the_training_reward_only(tmp_path):
    """The weighted penalty reaches the training environment; validation stays on the paper's reward, so a
    weighted run's validation scores and faithful reward compare with everyone else's."""
    from rllabel.envs import config_for
    from rllabel.errors import RLLabelError
    from rllabel.training.ppo import faithful_config

    ds = crowd()
    train(ds, _tiny(occlusion_weight=2.0), tmp_path / "w", progress=False, tensorboard=False)
    trained = json.loads((tmp_path / "w" / "config.json").read_text())["env"]["reward"]
    assert trained["occlusion_penalty"] == pytest.approx(0.2)
    paper = config_for(ds)
    weighted = replace(paper, reward=replace(paper.reward, occlusion_penalty=0.2))
    assert faithful_config(weighted).reward == faithful_config(paper).reward == paper.reward
    with pytest.raises(RLLabelError, match="occlusion weight"):
        train(ds, _tiny(occlusion_weight=0.0), tmp_path / "zero", progress=False, tensorboard=False)


def test_overlap_feature_run_keeps_its_observation_for_scoring(tmp_path):
    """``--overlap-feature`` reaches the training and validation environments and the checkpoint, so the
    harness scores the policy on the observation it was trained on."""
    from rllabel.envs import config_for
    from rllabel.evaluation.harness import evaluate

    ds = crowd()
    train(ds, _tiny(overlap_feature=True), tmp_path / "o", progress=False, tensorboard=False)
    assert json.loads((tmp_path / "o" / "config.json").read_text())["env"]["observation"]["overlap"] is True
    policy = load_policy(tmp_path / "o" / "best.pt", config_for(ds))
    assert policy.env_overrides["observation"].overlap
    result = evaluate(ds, "test", [("rl", "rl", str(tmp_path / "o" / "best.pt"))], log=lambda *a: None)
    assert np.isfinite(result["methods"]["rl"]["OCC"])
    from rllabel.evaluation.heatmap import value_heatmap  # the viewer's heatmap rebuilds that observation too

    hm = value_heatmap(str(tmp_path / "o" / "best.pt"), ds, config_for(ds), scene=0, label=1, step=3, grid=4)
    assert np.isfinite(hm["values"]).all() and hm["values"].std() > 0


def test_resume_without_a_checkpoint_starts_the_run_from_step_zero(tmp_path):
    """A run stopped before its first update saved nothing: resuming it is starting it (one consistent answer)."""
    said = []
    summary = train(crowd(), _tiny(), tmp_path / "empty", resume=True, progress=False, tensorboard=False,
                    log=said.append)
    assert summary["steps"] == _tiny().total_steps and any("starting it from step 0" in s for s in said)


def test_warm_start_imitates_the_force_baseline(tmp_path):
    summary = train(crowd(), _tiny(warm_start_steps=30), tmp_path, progress=False, tensorboard=False)
    assert (tmp_path / "warm_start.pt").is_file() and summary["steps"] > 0


TINY_SETS = ["--set", "ppo.num_envs=2", "--set", "ppo.horizon=10", "--set", "model.embed=16", "--set",
             "model.hidden=32"]


def test_cli_train_runs_and_reports(tmp_path):
    """A recipe run from the command line stops at exactly the steps asked for and records its recipe."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "rllabel.cli", "train", "--dataset", "synthetic-court", "--total-steps", "600",
         *TINY_SETS, "--set", "ppo.curriculum=[[0.0, 2]]", "--out", str(out), "--no-progress"],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "trained" in proc.stdout and (out / "best.pt").is_file()
    assert json.loads((out / "summary.json").read_text())["steps"] == 600
    recorded = json.loads((out / "config.json").read_text())
    assert recorded["train"]["curriculum"] == [[0.0, 2]] and "ppo.total_steps=600" in recorded["recipe_sets"]
    assert (out / "recipe.toml").read_text().startswith("# The recipe of rllabel's shipped NBA policy")
    assert torch.load(out / "best.pt", weights_only=True)["train"]["config"]["total_steps"] == 600
    bad = subprocess.run([sys.executable, "-m", "rllabel.cli", "train", "--resume", str(tmp_path / "none")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "nothing to resume" in bad.stderr


@pytest.mark.slow
def test_a_short_run_learns_to_cut_occlusion(tmp_path):
    """About a minute of PPO on the crowded row must cut OCC by at least 30 % against random actions (60k
    steps reached 0.14 of random's OCC when measured on 2026-12-23, 160k steps 0.07)."""
    ds = crowd(frames=76, n_scenes=6)
    cfg = _tiny(total_steps=60_000, num_envs=16, horizon=30, minibatch=1024, lr=1e-3, eval_every=3,
                model=ModelConfig(embed=32, hidden=64), threads=1, entropy=0.0)
    train(ds, cfg, tmp_path, progress=False, tensorboard=False)
    env_cfg = env_config("nba")
    learned = run_quick(make_world([ds.scenes[i] for i in (0, 1, 2, 3)], "court", env_cfg),
                        load_policy(tmp_path / "best.pt", env_cfg), np.arange(4))

    class Random:
        output, control_period, square_half, name = "action", 5, None, "random"

        def __init__(self):
            self.rng = np.random.default_rng(0)

        def reset(self, b, m):
            pass

        def __call__(self, obs, view):
            return self.rng.uniform(-1, 1, view.offsets.shape)

    rand = run_quick(make_world([ds.scenes[i] for i in (0, 1, 2, 3)], "court", env_cfg), Random(), np.arange(4))
    assert learned["OCC"].mean() <= 0.7 * rand["OCC"].mean(), (learned["OCC"].mean(), rand["OCC"].mean())


def test_value_heatmap_from_a_trained_checkpoint(tmp_path):
    from rllabel.evaluation.heatmap import save_heatmap_png, value_heatmap

    ds = crowd()
    train(ds, _tiny(), tmp_path, progress=False, tensorboard=False)
    hm = value_heatmap(str(tmp_path / "best.pt"), ds, env_config("nba"), scene=0, label=1, step=3, grid=6)
    assert hm["values"].shape == (6, 6) and np.isfinite(hm["values"]).all()
    assert hm["values"].std() > 0  # different actions, different values
    save_heatmap_png(hm, str(tmp_path / "h.png"))
    assert (tmp_path / "h.png").stat().st_size > 1000
    from rllabel.errors import RLLabelError

    with pytest.raises(RLLabelError, match="outside"):
        value_heatmap(str(tmp_path / "best.pt"), ds, env_config("nba"), scene=0, label=1, step=10_000, grid=4)


def _train_cmd(out, total):
    return [sys.executable, "-m", "rllabel.cli", "train", "--dataset", "synthetic-court", "--total-steps", str(total),
            *TINY_SETS, "--set", "ppo.eval_every=1000", "--set", "ppo.buffer_size=0", "--out", str(out),
            "--no-progress"]


def test_ctrl_c_saves_a_checkpoint_and_resume_continues(tmp_path):
    import signal
    import time

    out = tmp_path / "run"
    # ppo.buffer_size=0: an update (and a checkpoint) after every small collection, not after 204,800 steps.
    proc = subprocess.Popen(_train_cmd(out, 100_000_000), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while not (out / "checkpoint.pt").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr[-2000:]
    assert "Ctrl-C" in stderr and "Traceback" not in stderr and f"--resume {out}" in stdout + stderr
    step = torch.load(out / "checkpoint.pt", weights_only=True)["step"]
    assert step > 0
    resumed = subprocess.run([sys.executable, "-m", "rllabel.cli", "train", "--resume", str(out), "--total-steps",
                              str(step + 100), "--no-progress"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"resumed from {out / 'checkpoint.pt'} at step {step:,}" in resumed.stderr
    assert torch.load(out / "checkpoint.pt", weights_only=True)["step"] == step + 100


def test_sigterm_during_the_first_collection_stops_at_once_and_resume_starts_again(tmp_path):
    """SIGTERM is a Ctrl-C: said at once, the run stops within seconds during its first (long) collection,
    and the folder it leaves is one that --resume starts again."""
    import signal
    import time

    out = tmp_path / "run"
    cmd = _train_cmd(out, 10_000_000) + ["--set", "ppo.num_envs=8", "--set", "ppo.horizon=2000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while not (out / "progress.csv").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    time.sleep(1.0)  # inside the first collection (8 scenes x 400 decisions take far longer)
    proc.send_signal(signal.SIGTERM)
    t_sent = time.time()
    stdout, stderr = proc.communicate(timeout=120)
    assert time.time() - t_sent < 30, "the run did not stop soon after SIGTERM"
    assert proc.returncode == 130 and "SIGTERM: stopping the collection now" in stderr and "Traceback" not in stderr
    assert not (out / "checkpoint.pt").exists() and "--resume" in stderr
    again = subprocess.run([sys.executable, "-m", "rllabel.cli", "train", "--resume", str(out), "--total-steps", "100",
                            "--set", "ppo.num_envs=2", "--set", "ppo.horizon=10", "--no-progress"],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "starting it from step 0" in again.stderr, again.stderr[-2000:]


def test_bench_train_reports_throughput():
    from rllabel.bench import bench_train, format_train
    from rllabel.data import load_dataset

    result = bench_train(load_dataset("synthetic-court"), workers=(1,), iterations=1, num_envs=2, horizon=8,
                         embed=16, hidden=32)
    row = result["rows"][0]
    assert row["workers"] == 1 and row["steps"] > 0 and row["label_decisions_per_s"] > 0
    shares = [row[f"{k}_share"] for k in ("collect", "gae", "update")]
    assert all(0 <= x < 1 for x in shares) and 0 < sum(shares) <= 1.0  # where the time went, from the run's log
    assert format_train(result).splitlines()[-1].startswith("train_label_decisions_per_s: ")
    # collection = the simulation's step (observation apart) + the actor's inference
    assert row["simulation_s"] > 0 and row["observation_s"] > 0 and row["inference_s"] >= 0
    assert row["simulation_s"] + row["observation_s"] + row["inference_s"] == pytest.approx(row["collect_s"], rel=1e-6)
    assert "simulation / observation / inference" in format_train(result)


def test_checkpoints_of_the_retired_asymmetric_critic_are_refused_clearly(tmp_path):
    """Runs made with the asymmetric critic (a look-ahead of the recorded future, retired) cannot be resumed,
    and their value heatmap cannot be computed: each says so in one line."""
    from rllabel.errors import RLLabelError
    from rllabel.evaluation.heatmap import value_heatmap

    ds = crowd()
    cfg = _tiny()
    train(ds, cfg, tmp_path, progress=False, tensorboard=False)
    for name in ("checkpoint.pt", "best.pt"):
        state = torch.load(tmp_path / name, weights_only=True)
        state["critic_lookahead"] = [0.5, 1.0]
        torch.save(state, tmp_path / name)
    with pytest.raises(RLLabelError, match="retired asymmetric critic"):
        train(ds, cfg, tmp_path, resume=True, progress=False, tensorboard=False)
    with pytest.raises(RLLabelError, match="retired asymmetric critic"):
        value_heatmap(str(tmp_path / "best.pt"), ds, env_config("nba"), scene=0, label=1, step=2, grid=4)


def test_ctrl_c_during_the_warm_start_is_checkpointed_and_resumed(tmp_path, monkeypatch):
    import rllabel.training.warm_start as ws

    real = ws.fit_actor_critic

    def interrupted(actor, critic, data, target, updates, *args):
        real(actor, critic, data, target, 3, *args)
        raise KeyboardInterrupt

    monkeypatch.setattr(ws, "fit_actor_critic", interrupted)
    cfg = _tiny(warm_start_steps=10)
    with pytest.raises(KeyboardInterrupt):
        train(crowd(), cfg, tmp_path, progress=False, tensorboard=False, log=lambda s: None)
    saved = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert saved["warm_start_done"] == 3 and saved["step"] == 0
    monkeypatch.setattr(ws, "fit_actor_critic", real)
    lines = []
    summary = train(crowd(), cfg, tmp_path, resume=True, progress=False, tensorboard=False, log=lines.append)
    assert any("continuing the warm start after update 3 of 10" in s for s in lines)
    assert summary["iterations"] == 2
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=True)["warm_start_done"] == 10


def test_input_standardisation_is_measured_once_and_travels_with_the_run(tmp_path):
    """--input-norm: the statistics are measured before PPO (not the identity), stay fixed during training
    and a resume, and come back with the policy file."""
    ds = crowd()
    cfg = _tiny(model=replace(TINY, input_norm=True))
    train(ds, cfg, tmp_path, progress=False, tensorboard=False)
    key = "module.0.module.encoder.own_scale"
    first = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["actor"][key]
    assert not torch.allclose(first, torch.ones_like(first)) and (first > 0).all()
    train(ds, replace(cfg, total_steps=cfg.total_steps * 2), tmp_path, resume=True, progress=False,
          tensorboard=False)
    assert torch.equal(torch.load(tmp_path / "checkpoint.pt", weights_only=True)["actor"][key], first)
    policy = load_policy(tmp_path / "best.pt", env_config("nba"))
    assert torch.equal(policy.actor.state_dict()[key], first)
    m = run_quick(make_world(ds.scenes[:2], ds.kind, env_config("nba")), policy, np.arange(2))
    assert np.isfinite(m["OCC"]).all()


def test_a_run_checkpointed_before_a_model_field_existed_still_resumes(tmp_path):
    """A training checkpoint whose model entry lacks a field added later (here ``input_norm``) is the same
    model: the resume goes on instead of refusing it."""
    ds = crowd()
    cfg = _tiny()
    train(ds, cfg, tmp_path, progress=False, tensorboard=False)
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    del state["model"]["input_norm"]
    torch.save(state, tmp_path / "checkpoint.pt")
    summary = train(ds, replace(cfg, total_steps=cfg.total_steps * 2), tmp_path, resume=True, progress=False,
                    tensorboard=False)
    assert summary["steps"] >= cfg.total_steps * 2


def test_a_run_folder_written_before_recipe_files_still_resumes_from_the_command_line(tmp_path):
    """A run folder of older rllabel (no recipe.toml, flat reward settings in config.json and the checkpoint,
    DIST pricing switched on late) resumes with what it recorded, and its late term still starts at its step."""
    from rllabel.training.config import LEGACY_REWARD_FIELDS

    ds_name = "synthetic-court"
    out = tmp_path / "old"
    first = subprocess.run(_train_cmd(out, 200), capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    config = json.loads((out / "config.json").read_text())
    legacy = {"offset_path_penalty": 0.1, "label_path_penalty": 0.0, "crossing_weight": 1.0,
              "occlusion_weight": 1.0, "offset_path_penalty_from": 300}
    for d in (config["train"],):
        d.pop("reward"), d.pop("phases"), d.pop("schedule_steps"), d.pop("device")
        d.update(legacy)
    config.pop("recipe_sets")
    (out / "config.json").write_text(json.dumps(config))
    (out / "recipe.toml").unlink()
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    state.pop("train_config"), state.pop("recipe")
    state.update(legacy)
    torch.save(state, out / "checkpoint.pt")
    assert set(LEGACY_REWARD_FIELDS) <= set(config["train"]) and config["dataset"] == ds_name
    again = subprocess.run([sys.executable, "-m", "rllabel.cli", "train", "--resume", str(out), "--total-steps", "400",
                            "--no-progress"], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    resumed = json.loads((out / "config.json").read_text())["train"]
    assert resumed["phases"][0]["at_step"] == 300 and resumed["phases"][0]["reward"] == {"offset_path_penalty": 0.1}
    assert torch.load(out / "checkpoint.pt", weights_only=True)["step"] == 400
