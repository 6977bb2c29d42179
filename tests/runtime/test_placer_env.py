"""``LabelPlacer`` reproduces the MuJoCo environment's label trajectories (within 1 mm)."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.runtime import LabelPlacer

from runtime_helpers import replay

TOL_M = 1e-3


def test_nba_scene_whole_episode(nba_rollout, tiny_onnx):
    """Fed the environment's sampling (one frame per 0.02 s physics step), for the whole 15 s scene."""
    world, rec = nba_rollout
    steps = int(rec.steps[0])
    assert steps * world.config.layout.physics_dt >= 14.9
    # The tiny policy moves labels a lot: edges of the square are reached, so the clamp is exercised.
    off = rec.offsets[0, :steps]
    assert np.abs(off).max() >= world.config.layout.square_half - 1e-9
    assert np.abs(np.diff(off, axis=0)).sum() > 10.0  # metres of label motion
    dev = replay(LabelPlacer(tiny_onnx), world, rec)
    print(f"LabelPlacer vs environment, NBA scene 0, 50 Hz frames: max deviation {dev * 1e3:.6f} mm")
    assert dev <= TOL_M


@pytest.mark.parametrize("hz", [90, 60, 83])
def test_nba_scene_at_app_rates(nba_rollout, tiny_onnx, hz):
    """At 60-90 Hz the placer decides every 0.1 s of app time and interpolates between physics steps.

    Frames carry the objects as the environment holds them, so a decision read one app frame late still
    sees the environment's observation; the drawn offsets then equal the environment's, interpolated.
    """
    world, rec = nba_rollout
    dev = replay(LabelPlacer(tiny_onnx), world, rec, hz=hz)
    print(f"{hz} Hz frames: max deviation {dev * 1e3:.6f} mm")
    assert dev <= TOL_M


def test_campus_scene_with_objects_entering_and_leaving(tiny_ckpt, tmp_path):
    """Pedestrians appear and vanish (more objects than slots: slots are reused) and labels still match."""
    from rllabel.data.synthetic import synthetic_campus
    from rllabel.envs.config import env_config
    from rllabel.envs.factory import make_world
    from rllabel.evaluation.rollout import record
    from rllabel.export import export_onnx
    from rllabel.models.policy import load_policy

    sc = synthetic_campus(1, seed=0)[0]
    sc = sc.window(0, 151)  # 6 s keep the test fast
    world = make_world([sc], "campus", env_config("stu"))
    rec = record(world, load_policy(tiny_ckpt))
    occ = world.bank.occupant[0, : int(rec.steps[0]) + 1]
    assert sc.num_objects > world.num_slots or (np.diff((occ >= 0).astype(int), axis=0) != 0).any()
    export_onnx(tiny_ckpt, tmp_path / "stu.onnx", dataset="stu")
    dev = replay(LabelPlacer(tmp_path / "stu.onnx"), world, rec)
    print(f"campus scene: max deviation {dev * 1e3:.6f} mm")
    assert dev <= TOL_M


def _feature_policy_replays(tmp_path, name: str, seed: int = 0, scale_column: int | None = None, **observation):
    """A tiny policy trained (nominally) with these observation settings, recorded in the environment on 5 s
    of NBA scene 0 and exported: (its scoring overrides, the exported placer, the placer's largest deviation)."""
    from dataclasses import replace

    import torch

    from rllabel.data import load_dataset
    from rllabel.envs import config_for
    from rllabel.envs.factory import make_world
    from rllabel.envs.observations import observed_neighbour_dim
    from rllabel.evaluation.rollout import record
    from rllabel.export import export_onnx
    from rllabel.models.policy import load_policy, make_actor, policy_state

    from runtime_helpers import TINY

    ds = load_dataset("nba")
    cfg = config_for(ds)
    cfg = replace(cfg, observation=replace(cfg.observation, **observation))
    dims = (54, observed_neighbour_dim(cfg.observation), 2)
    torch.manual_seed(seed)
    actor = make_actor(*dims, TINY)
    actor.module[0].module.loc.weight.data.mul_(100.0)
    if scale_column is not None:  # make one neighbour value matter to the actions
        actor.module[0].module.encoder.neighbour_embed[0].weight.data[:, scale_column].mul_(50.0)
    ckpt = tmp_path / f"{name}.pt"
    torch.save(policy_state(actor, dims, TINY, "nba", {"env": cfg.to_dict()}), ckpt)
    policy = load_policy(ckpt, config_for(ds))
    scene = ds.scenes[0]
    short = replace(scene, positions=scene.positions[:125], present=scene.present[:125])
    world = make_world([short], ds.kind, cfg)
    rec = record(world, policy)
    export_onnx(ckpt, tmp_path / f"{name}.onnx")
    placer = LabelPlacer(tmp_path / f"{name}.onnx")
    return policy.env_overrides, placer, replay(placer, world, rec)


def test_overlap_feature_travels_to_the_runtime(tmp_path):
    """A policy that reads the overlap feature: its export carries the setting, and the placer rebuilds the
    same 14-value neighbours as the environment (same trajectories within 1 mm, NBA scene 0, 5 s)."""
    overrides, placer, deviation = _feature_policy_replays(tmp_path, "overlap", overlap=True)
    assert overrides["observation"].overlap  # scored with the observation it was trained on
    assert placer.config.observation.overlap
    assert deviation <= TOL_M


def test_aim_frame_travels_to_the_runtime_and_ignores_head_turns(tmp_path):
    """A policy trained in the aim frame: its export carries the frame, the placer matches the environment
    with the head turned (within 1 mm), and it draws the same labels whichever way the camera turns."""
    from dataclasses import replace

    import torch

    from rllabel.data import load_dataset
    from rllabel.envs import config_for
    from rllabel.envs.config import with_observation_frame
    from rllabel.envs.factory import make_world
    from rllabel.evaluation.rollout import record
    from rllabel.export import export_onnx
    from rllabel.models.policy import load_policy, policy_state

    from runtime_helpers import DIMS, TINY, tiny_actor

    ds = load_dataset("nba")
    cfg = with_observation_frame(config_for(ds), "aim")
    ckpt = tmp_path / "aim.pt"
    torch.save(policy_state(tiny_actor(), DIMS, TINY, "nba", {"env": cfg.to_dict()}), ckpt)
    scene = ds.scenes[0]
    short = replace(scene, positions=scene.positions[:125], present=scene.present[:125])
    recs = []
    for turn in (dict(), dict(yaw_range=(30.0, 30.0), pitch_range=(38.0, 38.0))):
        world = make_world([short], ds.kind, replace(cfg, **turn))
        recs.append(record(world, load_policy(ckpt, config_for(ds))))
    assert np.array_equal(recs[0].offsets, recs[1].offsets)  # the environment: one layout for both head poses
    export_onnx(ckpt, tmp_path / "aim.onnx")
    placer = LabelPlacer(tmp_path / "aim.onnx")
    assert placer.config.observation.frame == "aim"
    assert replay(placer, world, recs[1]) <= TOL_M  # the turned head's camera is what the app passes
    # A view-frame placer of the same network follows the head instead.
    view = LabelPlacer(tmp_path / "aim.onnx", frame="view")
    assert replay(view, world, recs[1]) > 10 * TOL_M


def test_crossing_feature_travels_to_the_runtime(tmp_path):
    """A policy that reads the crossing value: its export carries the setting and the placer rebuilds the values
    the environment computes, so the trajectories match within 1 mm over 5 s of NBA scene 0. (Lines that share
    an end, which the runtime and the environment would round apart, are tested in test_crossing_feature.py.)"""
    overrides, placer, deviation = _feature_policy_replays(tmp_path, "crossing", seed=1, scale_column=13, crossing=True)
    assert overrides["observation"].crossing
    assert placer.config.observation.crossing
    assert deviation <= TOL_M
