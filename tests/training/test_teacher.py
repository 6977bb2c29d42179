"""The look-ahead teacher, its use as a harness method, and distillation into the residual actor."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from rllabel.envs.config import env_config
from rllabel.errors import RLLabelError
from rllabel.evaluation.quick import run_quick
from rllabel.envs.factory import make_world
import rllabel.experiments.register  # noqa: F401  (the planners as methods, the distillation before PPO)
from rllabel.training.experiment import ExperimentConfig
from rllabel.experiments.lookahead import LookaheadPolicy, LookaheadTeacher, TeacherConfig, constant_velocity_bank
from rllabel.models.policy import load_policy
from rllabel.training.ppo import train
from tests.training.test_train import _tiny, crowd

RESIDUAL = env_config("nba", residual_force="nba")


def _objective(m):
    f = m["label_frames"].sum()
    return float((m["OCC"] * m["label_frames"]).sum() / f + (m["INT"] * m["label_frames"]).sum() / f
                 + 0.01 * m["extra_m"].sum() / m["labels"].sum())


def test_a_copied_world_replays_exactly():
    ds = crowd()
    src = make_world(ds.scenes[:2], "court", RESIDUAL)
    src.reset(scene_ids=np.arange(2))
    rng = np.random.default_rng(0)
    for _ in range(3):
        src.step(rng.uniform(-0.5, 0.5, (2, src.num_slots, 2)))
    dst = make_world(ds.scenes[:2], "court", RESIDUAL, num_slots=src.num_slots)
    dst.reset(scene_ids=np.arange(2))
    dst.copy_from(src, np.array([1, 0]))
    actions = rng.uniform(-0.5, 0.5, (2, src.num_slots, 2))
    a = src.step(actions)
    b = dst.step(actions[[1, 0]])
    np.testing.assert_array_equal(a.reward[[1, 0]], b.reward)
    np.testing.assert_array_equal(src.physics.offsets[[1, 0]], dst.physics.offsets)
    np.testing.assert_array_equal(src.obs.self_features[[1, 0]], dst.obs.self_features)


def test_constant_velocity_prediction_extrapolates_the_current_motion():
    ds = crowd()
    world = make_world(ds.scenes[:1], "court", RESIDUAL)
    world.reset(scene_ids=[0])
    world.step(np.zeros((1, world.num_slots, 2)))
    bank = constant_velocity_bank(world, horizon=2)
    pos, vel, _, _ = world._at(np.arange(1), world.k)
    dt = world.config.layout.physics_dt
    np.testing.assert_allclose(bank.positions[0, 7], pos[0] + 7 * dt * vel[0])
    assert bank.positions.shape[1] == 2 * world.config.physics_steps_per_decision + 1


def test_teacher_gains_are_measured_return_differences():
    from dataclasses import replace

    ds = crowd()
    world = make_world(ds.scenes[:2], "court", RESIDUAL)
    world.reset(scene_ids=np.arange(2))
    teacher = LookaheadTeacher(world, TeacherConfig(horizon=3, prediction="recorded"))
    corr, gain = teacher.plan()
    assert corr.shape == (2, world.num_slots, 2) and (gain >= 0).all() and (gain > 0).any()
    # Replaying one label's chosen correction (everyone else on the force baseline) in a fresh world with
    # the teacher's reward gives exactly the claimed gain in team return over the next 3 decisions.
    b, i = np.argwhere(gain > 0)[0]
    cfg = replace(RESIDUAL, reward=replace(RESIDUAL.reward, offset_path_penalty=teacher.config.path_penalty))
    returns = []
    for deviate in (False, True):
        probe = make_world(ds.scenes[:2], "court", cfg)
        probe.reset(scene_ids=np.arange(2))
        a = np.zeros((2, world.num_slots, 2))
        if deviate:
            a[b, i] = corr[b, i]
        total = 0.0
        for _ in range(3):
            total += probe.step(a).reward[b].sum()
            a = np.zeros_like(a)
        returns.append(total)
    assert returns[1] - returns[0] == pytest.approx(gain[b, i], abs=1e-9)


def test_the_teacher_needs_the_residual_world():
    world = make_world(crowd().scenes[:1], "court", env_config("nba"))
    with pytest.raises(RLLabelError, match="residual_force"):
        LookaheadTeacher(world)


@pytest.mark.parametrize("prediction", ["recorded", "constant-velocity"])
def test_the_lookahead_planner_beats_the_force_baseline_it_starts_from(prediction):
    ds = crowd()
    world = make_world(ds.scenes, "court", RESIDUAL)

    class Zero:  # the residual world with zero corrections is the tuned force baseline
        output = "action"

        def reset(self, b, m):
            pass

        def __call__(self, obs, view):
            return np.zeros(obs.agent_mask.shape + (2,))

    force = _objective(run_quick(world, Zero(), np.arange(len(ds.scenes))))
    policy = LookaheadPolicy("nba", TeacherConfig(horizon=5, prediction=prediction))
    policy.bind(world)
    planned = _objective(run_quick(world, policy, np.arange(len(ds.scenes))))
    assert planned < 0.9 * force


def test_lookahead_is_a_harness_method():
    from rllabel.evaluation.harness import evaluate, parse_methods

    ds = crowd()
    result = evaluate(ds, "test", parse_methods("force,lookahead"), log=lambda s: None)
    assert set(result["methods"]) == {"force", "lookahead"}


def test_every_lookahead_method_name_builds_its_planner():
    from rllabel.evaluation.harness import make_policy
    from rllabel.experiments.lookahead import LOOKAHEAD_METHODS

    configs = {name: make_policy(name, env_config("nba"), "nba").config for name in LOOKAHEAD_METHODS}
    assert configs["lookahead"] == TeacherConfig(prediction="constant-velocity")
    assert configs["lookahead-oracle"].prediction == "recorded"
    assert configs["lookahead-wide"].horizon == 10 and configs["lookahead-wide"].radii == (0.33, 1.0)
    assert configs["lookahead-lean"].path_penalty == 2.5 and configs["lookahead-lean"].prediction == "constant-velocity"
    assert len(set(configs.values())) == len(configs)


def test_distillation_only_run_writes_a_policy_and_resumes_by_pass(tmp_path):
    ds = crowd()
    cfg = _tiny(total_steps=0, experiment=ExperimentConfig(residual=True, teacher_passes=1, teacher_horizon=2,
                                                           teacher_updates=5, residual_dead_band=0.1))
    summary = train(ds, cfg, tmp_path, progress=False, tensorboard=False)
    assert summary["steps"] == 0
    state = torch.load(tmp_path / "best.pt", weights_only=True)
    assert state["train"]["distill_pass"] == 1 and state["residual_dead_band"] == pytest.approx(0.1)
    policy = load_policy(tmp_path / "best.pt", env_config("nba"))
    assert policy.env_overrides == {"residual_force": "nba", "residual_dead_band": pytest.approx(0.1)}
    history = json.loads((tmp_path / "distill.json").read_text())
    assert len(history) == 1 and "val/objective" in history[0]
    # A second pass asked for later continues after the saved one (a killed run resumes the same way).
    (tmp_path / "checkpoint.pt").unlink()
    from dataclasses import replace

    more = replace(cfg, experiment=replace(cfg.experiment, teacher_passes=2))
    train(ds, more, tmp_path, resume=True, progress=False, tensorboard=False)
    history = json.loads((tmp_path / "distill.json").read_text())
    assert [h["pass"] for h in history] == [0, 1] and history[1]["samples"] > history[0]["samples"]


def test_distillation_needs_the_residual_variant(tmp_path):
    with pytest.raises(RLLabelError, match="teacher_passes needs residual"):
        train(crowd(), _tiny(experiment=ExperimentConfig(teacher_passes=1)), tmp_path, progress=False,
              tensorboard=False)
