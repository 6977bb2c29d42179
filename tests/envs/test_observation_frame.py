"""The aim frame: policies that observe through it place labels the same however the viewer turns the head."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from rllabel.envs.config import LabelEnvConfig, ObservationConfig, env_config, with_observation_frame
from rllabel.envs.factory import make_world
from rllabel.errors import RLLabelError
from rllabel.evaluation.rollout import record
from rllabel.geometry.camera import AIM_POINT, Camera, aim_rotation
from rllabel.models.policy import LearnedPolicy, ModelConfig, load_policy, make_actor, policy_state
from tests.conftest import line_scene

TURNS = [dict(yaw_range=(30.0, 30.0)), dict(yaw_range=(-30.0, -30.0), pitch_range=(35.0, 35.0)),
         dict(pitch_range=(55.0, 55.0)), dict(yaw_range=(-20.0, 20.0), pitch_range=(33.0, 57.0))]


def _aim(**cfg) -> LabelEnvConfig:
    return with_observation_frame(env_config("nba", **cfg), "aim")


TINY = ModelConfig(embed=16, hidden=32)


def _actor():
    torch.manual_seed(0)
    actor = make_actor(54, 13, 2, TINY)
    actor.module[0].module.loc.weight.data.mul_(100.0)  # O(1) actions: labels move far and fast
    return actor


@pytest.fixture(scope="module")
def scenes():
    return [line_scene(5, seed=s) for s in range(2)]


def test_the_aim_rotation_of_the_authors_camera_is_their_rotation():
    """At the authors' camera, nearer or farther along its line of sight, the aim frame is the camera itself."""
    for distance in (0.0, -2.0, 3.0):
        cam = Camera.default(1, distance=distance)
        assert np.array_equal(cam.aimed_at(AIM_POINT).rot, cam.rot)
    # Any head turn about the same eye gives the same aim frame.
    turned = Camera.default(3, yaw_deg=np.array([-30.0, 0.0, 30.0]), pitch_deg=np.array([35.0, 45.0, 55.0]))
    assert np.array_equal(turned.aimed_at(AIM_POINT).rot, np.broadcast_to(Camera.default(1).rot, (3, 3, 3)))
    # Looking at a point to the right turns the frame right (camera -z points at the aim point).
    rot = aim_rotation(np.array([0.0, 0.0, 2.0]), (5.0, 5.0, 2.0))
    assert np.allclose(-rot[:, 2], np.array([1.0, 1.0, 0.0]) / np.sqrt(2))


@pytest.mark.parametrize("turn", TURNS)
def test_a_head_turn_leaves_the_aim_frame_observation_unchanged(scenes, turn):
    base = make_world(scenes, "court", _aim(), seed=0)
    turned = make_world(scenes, "court", _aim(**turn), seed=0)
    a, b = base.reset(scene_ids=np.arange(2)), turned.reset(scene_ids=np.arange(2))
    assert not np.array_equal(base.camera.rot, turned.camera.rot)
    for name in ("self_features", "neighbours", "neighbour_mask"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # In the view frame the same turn changes what the policy sees.
    view = make_world(scenes, "court", env_config("nba", **turn), seed=0).reset(scene_ids=np.arange(2))
    assert not np.array_equal(a.self_features, view.self_features)


def test_at_the_authors_viewpoint_both_frames_see_the_same(scenes):
    view = make_world(scenes, "court", env_config("nba"), seed=0).reset(scene_ids=np.arange(2))
    aim = make_world(scenes, "court", _aim(), seed=0).reset(scene_ids=np.arange(2))
    assert np.array_equal(view.self_features, aim.self_features)
    assert np.array_equal(view.neighbours, aim.neighbours)


def test_a_policy_in_the_aim_frame_places_the_same_layout_under_head_turns(scenes):
    """The whole rollout: the same label paths to the bit, so the same OCC, INT and DIST up to rounding."""
    policy = LearnedPolicy(_actor())
    ref = record(make_world(scenes, "court", _aim(), seed=0), policy)
    assert np.abs(ref.offsets).max() > 0.5  # the labels did move
    for turn in TURNS[:2]:
        rec = record(make_world(scenes, "court", _aim(**turn), seed=0), policy)
        assert np.array_equal(rec.offsets, ref.offsets)
    moved = record(make_world(scenes, "court", env_config("nba", **TURNS[0]), seed=0), policy)
    assert not np.array_equal(moved.offsets, ref.offsets)


def test_frame_settings_are_checked_and_travel_with_the_configuration():
    with pytest.raises(RLLabelError, match="observation.frame must be one of view, aim"):
        ObservationConfig(frame="head")
    for bad in [(0.0, 1.0), (0.0, float("nan"), 0.0), "abc", (True, 0.0, 0.0)]:
        with pytest.raises(RLLabelError, match="aim_point must be three finite numbers"):
            ObservationConfig(frame="aim", aim_point=bad)
    cfg = replace(_aim(), observation=replace(_aim().observation, aim_point=(1.0, 2.0, 0.5)))
    again = LabelEnvConfig.from_dict(cfg.to_dict())
    assert again == cfg and again.observation.aim_point == (1.0, 2.0, 0.5)
    assert LabelEnvConfig.from_dict(env_config("nba").to_dict()).observation.frame == "view"  # the authors'


def test_a_checkpoint_trained_in_the_aim_frame_is_scored_in_it(tmp_path):
    """Its policy knows only the aim frame's features, so it brings that frame to any task it is scored in;
    a view-frame checkpoint takes the frame the evaluation asks for."""
    actor = _actor()
    aim_cfg = replace(_aim(), observation=replace(_aim().observation, aim_point=(0.0, 2.0, 0.0)))
    torch.save(policy_state(actor, (54, 13, 2), TINY, "nba", {"env": aim_cfg.to_dict()}), tmp_path / "aim.pt")
    torch.save(policy_state(actor, (54, 13, 2), TINY, "nba", {"env": env_config("nba").to_dict()}), tmp_path / "view.pt")
    obs = load_policy(tmp_path / "aim.pt", env_config("nba")).env_overrides["observation"]
    assert obs.frame == "aim" and obs.aim_point == (0.0, 2.0, 0.0)
    assert "observation" not in load_policy(tmp_path / "view.pt", env_config("nba")).env_overrides
    assert "observation" not in load_policy(tmp_path / "view.pt", _aim()).env_overrides
