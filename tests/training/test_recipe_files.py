"""Recipes are files: each shipped one resolves to what its policy was trained with, bad ones fail in one line,
phases switch reward terms on at their step, and a short run of every recipe trains end to end."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import torch

from rllabel.errors import RLLabelError
from rllabel.training.config import (Phase, reward_terms_at, schedule_fraction, train_config)
from rllabel.training.recipe import RUN_FIELDS, load_recipe, recipe_from_text, recipes_dir

ROOT = Path(__file__).resolve().parents[2]
RECIPES = ("nba", "stu", "mlagents-nba", "mlagents-stu", "nba-mixed", "stu-mixed")
ONE_UPDATE = 20_480 * 2
"""More agent-steps than one update of the shipped recipes gathers (a collection of 32 scenes can pass the buffer)."""


def _learnt_with(cfg) -> dict:
    """What a configuration learns with: everything but how the run is executed (threads, workers, device)."""
    d = cfg.to_dict()
    for k in RUN_FIELDS:
        d.pop(k)
    return d


SHIPPED_RECIPES = {"nba": "nba-viewpoints-finetune", "nba-base": "nba", "stu": "stu-mixed-finetune", "stu-base": "stu"}
"""Each file in policies/ and the recipe that trained it (a ``*-base.pt`` is where a fine-tuning recipe starts)."""


@pytest.mark.parametrize("policy", sorted(SHIPPED_RECIPES))
def test_each_shipped_recipe_resolves_to_the_configuration_in_its_policy_file(policy):
    name = SHIPPED_RECIPES[policy]
    state = torch.load(ROOT / "policies" / f"{policy}.pt", weights_only=True)
    from rllabel.training.config import config_from_dict

    stored = config_from_dict(state["train"]["config"])
    recipe = load_recipe(name, [f"ppo.seed={stored.seed}"])
    assert state["train"]["recipe"] == (ROOT / "recipes" / f"{name}.toml").read_text()
    resolved = recipe.config
    # A phase begins at the first update that reaches its step: the stored start lies within one update of it.
    for ran, asked in zip(stored.phases, resolved.phases, strict=True):
        assert 0 <= ran.at_step - asked.at_step < ONE_UPDATE
    stored = replace(stored, phases=resolved.phases)
    assert _learnt_with(resolved) == _learnt_with(stored)


@pytest.mark.parametrize("name", ["mlagents-nba", "mlagents-stu"])
def test_the_authors_recipe_files_are_the_authors_settings(name):
    dataset = name.split("-")[1]
    resolved = load_recipe(name).config
    assert resolved.total_steps == 20_000_000  # the authors' run length
    assert _learnt_with(replace(resolved, total_steps=4_000_000)) == _learnt_with(train_config(dataset))


def test_every_recipe_file_in_the_folder_loads():
    files = sorted(p.stem for p in recipes_dir().glob("*.toml"))
    assert set(RECIPES) <= set(files)
    for name in files:
        assert load_recipe(name).text.startswith("#")


BAD = {
    "not toml": ("[ppo\nlr = 1", "not valid TOML"),
    "unknown section": ("[optimiser]\nlr = 1", "unknown section"),
    "unknown key": ("[ppo]\nlearning_rate = 1", "unknown key 'learning_rate'"),
    "wrong type": ("[ppo]\nlr = 'fast'", "lr must be a number"),
    "unknown reward term": ("[task.reward]\nspeed_bonus = 1.0", "unknown key 'speed_bonus'"),
    "zero weight": ("[task.reward]\ncrossing_penalty = 0.0", "crossing weight must be positive"),
    "phase without start": ("[[phases]]\nreward = { offset_path_penalty = 0.1 }", "exactly one of at_step"),
    "bad model": ("[model]\nembed = 30\nheads = 4", "not a multiple"),
    "unknown experiment": ("[experiment]\ncritic_lookahead = 1", "unknown key 'critic_lookahead' in \\[experiment\\]"),
    "experiment type": ("[experiment]\nresidual = 1", "residual must be true or false"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_recipe_is_one_clear_error(case):
    text, message = BAD[case]
    with pytest.raises(RLLabelError, match=message):
        recipe_from_text(text, "bad.toml")


@pytest.mark.parametrize("item, message", [("ppo.seed", "SECTION.KEY=VALUE"), ("seed=1", "SECTION.KEY=VALUE"),
                                           ("ppo.lr=[1,", "not a TOML value"), ("ppo.epochs=many", "must be a number")])
def test_a_bad_set_value_is_one_clear_error(item, message):
    with pytest.raises(RLLabelError, match=message):
        load_recipe("nba", [item])


def test_a_bad_recipe_from_the_command_line_is_one_line_and_exit_2(tmp_path, capsys):
    from rllabel.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("[ppo]\nlr = 'fast'\n")
    assert main(["train", "--recipe", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lr must be a number" in err[0]
    assert not (tmp_path / "run").exists()


def test_set_values_override_the_file():
    cfg = load_recipe("stu", ["ppo.seed=3", "model.embed=32", "task.reward.crossing_penalty=0.3",
                              'data.extra_train=""']).config
    assert (cfg.seed, cfg.model.embed, cfg.reward, cfg.extra_train) == (3, 32, {"crossing_penalty": 0.3}, "")


def test_observation_keys_reach_the_task_the_policy_is_scored_in():
    from rllabel.data import load_dataset
    from rllabel.training.task import scoring_config

    cfg = load_recipe("nba", ['task.frame="aim"', "task.crossing=true"]).config
    obs = scoring_config(load_dataset("synthetic-court"), cfg).observation
    assert (obs.frame, obs.crossing, obs.overlap) == ("aim", True, True)
    with pytest.raises(RLLabelError, match="observation.frame must be one of view, aim"):
        scoring_config(load_dataset("synthetic-court"), load_recipe("nba", ['task.frame="head"']).config)


def test_experiment_keys_set_the_research_variants_block():
    from rllabel.training.experiment import ExperimentConfig

    assert load_recipe("nba").config.experiment == ExperimentConfig()  # the shipped recipe runs none
    cfg = load_recipe("nba", ["experiment.residual=true", "experiment.residual_dead_band=0.1",
                              "experiment.teacher_passes=2", "experiment.teacher_prediction=recorded"]).config
    assert cfg.experiment == ExperimentConfig(residual=True, residual_dead_band=0.1, teacher_passes=2,
                                              teacher_prediction="recorded")
    text = "[experiment]\nresidual = true\nteacher_horizon = 3\n"
    assert recipe_from_text(text).config.experiment == ExperimentConfig(residual=True, teacher_horizon=3)


def test_phases_switch_reward_terms_and_schedules_on_at_their_step():
    cfg = train_config("stu", total_steps=6_000_000, schedule_steps=4_000_000, reward={"crossing_penalty": 0.2},
                       phases=(Phase(at_step=4_000_000, reward={"offset_path_penalty": 0.1}, schedule_steps=6_000_000),
                               Phase(at_fraction=0.9, reward={"crossing_penalty": 0.5})))
    assert reward_terms_at(cfg, 3_999_999) == {"crossing_penalty": 0.2}
    assert reward_terms_at(cfg, 4_000_000) == {"crossing_penalty": 0.2, "offset_path_penalty": 0.1}
    assert reward_terms_at(cfg, 5_400_000) == {"crossing_penalty": 0.5, "offset_path_penalty": 0.1}
    assert schedule_fraction(cfg, 2_000_000) == pytest.approx(0.5)
    assert schedule_fraction(cfg, 4_500_000) == pytest.approx(0.75)


def test_a_phase_begins_at_exactly_its_step_and_prices_the_training_reward(tmp_path):
    """The update before a phase stops at its step; from there the training environment has its terms."""
    import csv
    import json

    from tests.training.test_train import _tiny, crowd

    at = 300
    cfg = _tiny(total_steps=600, phases=(Phase(at_step=at, reward={"offset_path_penalty": 5.0}),))
    train_ds = crowd()
    from rllabel.training.ppo import train

    train(train_ds, cfg, tmp_path, progress=False, tensorboard=False)
    rows = list(csv.DictReader(open(tmp_path / "progress.csv")))
    steps = [int(r["step"]) for r in rows]
    assert at in steps and steps[-1] == 600
    assert json.loads((tmp_path / "config.json").read_text())["train"]["phases"][0]["at_step"] == at
    before = [float(r["reward/movement"]) for r in rows if int(r["step"]) <= at]
    after = [float(r["reward/movement"]) for r in rows if int(r["step"]) > at]
    assert min(before) > max(after)  # the priced term appears in the logged movement term, after its step only
    assert all(f"reward/{t}" in rows[0] for t in ("occlusion", "crossing", "movement"))


@pytest.mark.parametrize("name", RECIPES)
def test_a_short_run_of_each_recipe_trains_end_to_end(tmp_path, name):
    """Every shipped recipe, shrunk by --set values only, trains on small scenes of its setting (court or campus)."""
    from rllabel.training.ppo import train
    from rllabel.training.task import build_task
    from tests.training.test_train import crowd

    court = crowd()
    data = court if not name.endswith(("stu", "stu-mixed")) else replace(court, name="crowd-campus", kind="campus")
    recipe = load_recipe(name, ["ppo.num_envs=2", "ppo.horizon=8", "ppo.buffer_size=0", "ppo.total_steps=200",
                                "model.embed=16", "model.hidden=32", 'data.extra_train=""', "run.threads=1",
                                "ppo.minibatch=128", "data.procedural_scenes=2", 'ppo.select_suite=""'])
    cfg = recipe.config
    if cfg.phases:  # bring the phases inside the short run
        cfg = replace(cfg, phases=tuple(replace(p, at_step=100) for p in cfg.phases))
    summary = train(data, cfg, tmp_path, progress=False, tensorboard=False, recipe_text=recipe.text)
    assert summary["steps"] == 200 and (tmp_path / "best.pt").is_file()
    assert (tmp_path / "recipe.toml").read_text() == recipe.text
    if name.endswith("mixed"):  # the mixture: procedural scenes joined the train split only
        task = build_task(data, cfg)
        assert len(task.dataset.splits["train"]) == 4 * len(data.splits["train"]) + 2
        assert task.val_ids == data.splits["val"] and task.training.yaw_range == (-35.0, 35.0)


def test_selection_on_a_suites_validation_part_chooses_best_pt(tmp_path):
    """ppo.select_suite: the suite's validation entries of the data set's kind are scored at every validation and
    best.pt is chosen on the mean objective; its test entries are never built."""
    import csv

    from tests.training.test_train import _tiny, crowd
    from rllabel.training.ppo import train

    suite = tmp_path / "mine.toml"
    suite.write_text('format = 1\nname = "mine"\n'
                     '[[entry]]\nname = "crowded-val"\npart = "val"\nwin = false\nbuild = "synthetic"\n'
                     'objects = 6\nseeds = [77001]\n'
                     '[[entry]]\nname = "never-built"\npart = "test"\nwin = true\nbuild = "eth"\n'
                     'file = "no/such/file.txt"\nwindows = [0]\n')
    cfg = _tiny(select_suite=str(suite))
    train(crowd(), cfg, tmp_path / "run", progress=False, tensorboard=False)
    rows = list(csv.DictReader(open(tmp_path / "run" / "progress.csv")))
    assert rows[0]["select/crowded-val/objective"] != ""
    mean = [(float(r["val/objective"]) + float(r["select/crowded-val/objective"])) / 2 for r in rows]
    assert [float(r["select/objective"]) for r in rows] == pytest.approx(mean)
    best = torch.load(tmp_path / "run" / "best.pt", weights_only=True)
    assert best["train"]["step"] == int(rows[mean.index(min(mean))]["step"])


@pytest.mark.parametrize("name", ["nba-viewpoints-finetune", "nba-wideturn-finetune", "stu-viewpoints-finetune",
                                  "stu-mixed-finetune", "stu-mixed256-finetune"])
def test_a_fine_tuning_recipe_starts_from_its_shipped_policy(tmp_path, name):
    """The fine-tuning recipes name a shipped policy in ppo.init_from: a short run loads its actor and critic
    (the same sizes, the same observation) and its first update moves the weights only a little from them."""
    from rllabel.training.ppo import train
    from tests.training.test_train import crowd

    court = crowd()
    data = court if name.startswith("nba") else replace(court, name="crowd-campus", kind="campus")
    recipe = load_recipe(name, ["ppo.num_envs=2", "ppo.horizon=8", "ppo.buffer_size=0", "ppo.total_steps=64",
                                'data.extra_train=""', "run.threads=1", "ppo.minibatch=32", 'ppo.select_suite=""']
                         + (["data.procedural_scenes=2"] if "mixed" in name else []))
    start = torch.load(ROOT / recipe.config.init_from, weights_only=True)
    train(data, recipe.config, tmp_path, progress=False, tensorboard=False, recipe_text=recipe.text)
    after = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    for part in ("actor", "critic"):
        for key, before in start[part].items():
            now = after[part][key]
            assert now.shape == before.shape
            if before.is_floating_point() and before.numel() > 1:
                assert (now - before).norm() <= 0.1 * before.norm() + 1e-3, f"{part}.{key} is not the policy's"


def test_init_from_finds_a_shipped_policy_outside_the_checkout(tmp_path, monkeypatch):
    """``ppo.init_from = "policies/nba-base.pt"`` read from another folder (an installed rllabel) is the shipped
    file; a path that exists is taken as given, and a missing one stays missing (load_checkpoint names it)."""
    from rllabel.resources import policies_dir
    from rllabel.training.ppo import init_from_path

    monkeypatch.chdir(tmp_path)
    assert init_from_path("policies/nba-base.pt") == policies_dir() / "nba-base.pt"
    (tmp_path / "policies").mkdir()
    (tmp_path / "policies" / "nba-base.pt").write_bytes(b"mine")
    assert init_from_path("policies/nba-base.pt") == Path("policies/nba-base.pt")
    assert init_from_path("policies/no-such.pt") == Path("policies/no-such.pt")
