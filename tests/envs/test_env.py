"""The TorchRL environment: specs, determinism, rewards, padding and changing object counts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rllabel.data.trajectories import Trajectories
from rllabel.envs.config import env_config
from rllabel.envs.label_env import REWARD_TERMS, LabelPlacementEnv
from rllabel.errors import RLLabelError
from rllabel.envs.factory import make_world
from tests.conftest import enter_leave_scene, line_scene


def _env(scenes, num_envs=3, seed=0, **cfg):
    return LabelPlacementEnv(scenes, "court", env_config("nba", **cfg), num_envs=num_envs, seed=seed)


def _random_rollout(env, steps, seed):
    gen = torch.Generator().manual_seed(seed)
    shape = env.action_spec["agents", "action"].shape

    def policy(td):
        td.set(("agents", "action"), torch.rand(shape, generator=gen) * 2 - 1)
        return td

    env.set_seed(seed)
    return env.rollout(steps, policy=policy, break_when_any_done=False)


def test_check_env_specs(small_scenes):
    check_env_specs(_env(small_scenes))


def test_observations_are_float32_from_the_world_on(small_scenes):
    """The world builds float32 features, so the wrapper hands them to TorchRL without a copy, and they
    equal the float64 geometry to float32 precision."""
    from rllabel.envs.observations import build_observation, ray_points
    from rllabel.geometry.occlusion import SceneState, project_state

    env = _env(small_scenes)
    env.reset()
    env.rand_step()
    obs = env.world.obs
    assert obs.self_features.dtype == np.float32 and obs.neighbours.dtype == np.float32
    own = env._pack(obs, None, np.zeros(obs.agent_mask.shape))["agents", "observation", "own"]
    assert own.dtype == torch.float32 and np.shares_memory(own.numpy(), obs.self_features)

    rng = np.random.default_rng(0)
    cam, lay, oc = env.world.camera.take(np.arange(1)), env.config.layout, env.config.observation
    pos = rng.uniform(-5, 5, (1, 6, 2))
    label = np.concatenate([pos + rng.uniform(-1, 1, pos.shape), np.full((1, 6, 1), lay.label_height)], -1)
    proj = project_state(cam, SceneState(label, pos, np.ones((1, 6), bool)), lay)
    vel = np.concatenate([rng.normal(size=(1, 6, 2)), np.zeros((1, 6, 1))], -1)
    self_feat, neigh, mask = build_observation(cam, proj, vel * 0.5, vel, np.ones((1, 6), bool), 4,
                                               oc.depth_scale, oc.velocity_scale)
    p_l = ray_points(cam, proj.label_cam, proj.label_depth, oc.depth_scale)  # float64
    p_o = ray_points(cam, proj.object_cam, proj.object_depth, oc.depth_scale)
    np.testing.assert_allclose(self_feat[0, :, :3], p_l[0], atol=1e-6)
    # Each neighbour's relative position equals the float64 difference of the candidate and the label.
    cands = np.concatenate([p_l[0], p_o[0]])
    for j in range(6):
        for slot in range(4):
            rel = neigh[0, j, slot, 1:4]
            diffs = np.abs(cands - p_l[0, j] - rel).max(-1)
            assert mask[0, j, slot] and diffs.min() < 1e-6


def test_same_seed_same_rollout(small_scenes):
    a = _random_rollout(_env(small_scenes), 12, seed=3)
    b = _random_rollout(_env(small_scenes), 12, seed=3)
    assert (a == b).all()
    c = _random_rollout(_env(small_scenes), 12, seed=4)
    assert not torch.equal(a["next", "agents", "reward"], c["next", "agents", "reward"])


def test_reward_is_sum_of_terms(small_scenes):
    td = _random_rollout(_env(small_scenes), 10, seed=1)
    terms = sum(td["next", "agents", "reward_terms", t] for t in REWARD_TERMS)
    torch.testing.assert_close(td["next", "agents", "reward"], terms)
    # Overlapping labels (objects 1 m apart, panels 0.9 m wide) must produce occlusion penalties.
    assert (td["next", "agents", "reward_terms", "occlusion"] < 0).any()


def test_reward_terms_follow_config_values():
    # Objects far apart: no occlusion or crossing, so each physics step gives the bonus.
    far = line_scene(2, spacing=6.0)
    env = _env([far], num_envs=1)
    td = env.reset()
    td.set(("agents", "action"), torch.zeros(1, 2, 2))
    out = env.step(td)["next", "agents"]
    torch.testing.assert_close(out["reward_terms", "occlusion"], torch.full((1, 2, 1), 5 * 0.01))
    torch.testing.assert_close(out["reward_terms", "crossing"], torch.full((1, 2, 1), 5 * 0.01))
    torch.testing.assert_close(out["reward_terms", "movement"], torch.full((1, 2, 1), 2 * 0.001))
    td = env.reset()
    td.set(("agents", "action"), torch.full((1, 2, 2), 0.5))
    out = env.step(td)["next", "agents"]
    torch.testing.assert_close(out["reward_terms", "movement"], torch.full((1, 2, 1), -2 * 0.001))


def test_label_path_penalty_prices_the_dist_metric_step_by_step():
    """With one physics step per decision, the world's view after every step gives every sample the DIST
    metric sees: the priced run's movement reward falls by W times the labels' extra path (label path minus
    object path where both samples are present), objects entering and leaving included."""
    scenes = [line_scene(4, speed=1.5), enter_leave_scene()]
    base = env_config("nba", physics_steps_per_decision=1)
    weight = 0.7
    priced = replace(base, reward=replace(base.reward, label_path_penalty=weight))
    worlds = make_world(scenes, "court", priced), make_world(scenes, "court", base)
    for world in worlds:
        world.reset()
    rng = np.random.default_rng(0)
    charged = extra = 0.0
    for _ in range(80):
        actions = rng.uniform(-1, 1, (2, worlds[0].num_slots, 2))
        before = worlds[0].view()
        with_price, without = (world.step(actions) for world in worlds)
        after = worlds[0].view()
        charged += float((without.reward_movement - with_price.reward_movement).sum()) / weight
        both = before.present & after.present
        label_step = np.linalg.norm(after.object_pos + after.offsets - before.object_pos - before.offsets, axis=-1)
        object_step = np.linalg.norm(after.object_pos - before.object_pos, axis=-1)
        extra += float(np.where(both, label_step - object_step, 0.0).sum())
    assert extra > 1.0  # the random actions moved the labels
    assert charged == pytest.approx(extra, rel=1e-9)


def test_padded_agents_get_zero_reward_and_never_move():
    scenes = [line_scene(2, seed=0), line_scene(5, seed=1)]
    env = LabelPlacementEnv(scenes, "court", env_config("nba"), num_envs=2, seed=0)
    assert env.num_slots == 5
    env.world.reset(scene_ids=np.array([0, 1]))
    for _ in range(8):
        env.world.step(np.ones((2, 5, 2)))
        assert np.all(env.world.physics.offsets[0, 2:] == 0.0)
        assert np.all(env.world.last.offsets[0, :, 2:] == 0.0)
    td = env.reset()
    env.world.reset(scene_ids=np.array([0, 1]))  # env 0 plays the 2-object scene
    td.set(("agents", "action"), torch.ones(2, 5, 2))
    out = env.step(td)["next"]
    mask = out["agents", "mask"]
    reward = out["agents", "reward"][..., 0]
    assert not mask[0, 2:].any() and mask[1].all()
    assert torch.all(reward[0, 2:] == 0)
    assert torch.all(out["agents", "observation", "own"][0, 2:] == 0)
    assert not out["agents", "observation", "neighbour_mask"][0, 2:].any()


def test_objects_appearing_and_vanishing():
    env = LabelPlacementEnv([enter_leave_scene()], "court", env_config("nba"), num_envs=1, seed=0)
    world = env.world
    world.reset(scene_ids=np.array([0]))
    slots_present = []
    for d in range(int(world.bank.num_decisions[0])):
        slots_present.append(world.obs.present[0].copy())
        res = world.step(np.ones((1, world.num_slots, 2)))
        # Absent slots: no reward, no label movement.
        absent = ~world.last.present[0]
        assert np.all(world.last.offsets[0][absent] == 0.0)
        assert np.all(res.reward[0][~res.controlled[0]] == 0.0)
    counts = [int(p.sum()) for p in slots_present]
    assert counts[0] == 2 and max(counts) == 3 and counts[-1] == 2
    # A label whose object appears starts at its anchor, with a fresh frame stack.
    assert world.bank.present[0, :, :].sum(-1).max() == 3


def test_curriculum_limits_controlled_labels(small_scenes):
    env = _env(small_scenes, num_controlled=2)
    td = env.reset()
    assert int(td["agents", "mask"].sum(-1).max()) == 2
    env.world.num_controlled = None
    td = env.reset()
    assert int(td["agents", "mask"].sum(-1).min()) == 4


def test_viewpoint_randomisation_changes_observation(small_scenes):
    fixed = _env(small_scenes, num_envs=2).reset()
    turned = _env(small_scenes, num_envs=2, yaw_range=(-30.0, 30.0), pitch_range=(30.0, 60.0)).reset()
    assert not torch.allclose(fixed["agents", "observation", "own"], turned["agents", "observation", "own"])


def test_no_scenes_is_a_clear_error():
    with pytest.raises(RLLabelError, match="no scenes"):
        LabelPlacementEnv([], "court", env_config("nba"), num_envs=1)


def test_uncontrolled_labels_stay_above_their_objects(small_scenes):
    env = _env(small_scenes, num_envs=1, num_controlled=1)
    env.world.reset(scene_ids=np.array([0]))
    ctrl = env.world.obs.agent_mask[0].copy()
    for _ in range(5):
        env.world.step(np.ones((1, 4, 2)))
    assert np.all(env.world.physics.offsets[0][~ctrl] == 0.0)
    assert np.all(env.world.physics.offsets[0][ctrl] > 0.0)


def test_observation_features_of_a_simple_scene():
    env = _env([line_scene(2, spacing=2.0)], num_envs=1)
    td = env.reset()
    own = td["agents", "observation", "own"][0]
    neigh = td["agents", "observation", "neighbours"][0]
    nmask = td["agents", "observation", "neighbour_mask"][0]
    # Two objects: each label sees the other label and the other object (never its own object).
    assert nmask.sum(-1).tolist() == [2, 2]
    assert sorted(neigh[0, :2, 0].tolist()) == [0.0, 1.0]  # one label (0), one object (1)
    # Frame stack at reset: three identical copies of the 18-value self vector.
    torch.testing.assert_close(own[:, :18], own[:, 18:36])
    # Own object is below its label on screen: relative v < 0, and the panel normal (camera frame) is a
    # unit vector pointing back at the camera.
    assert torch.all(own[:, 10] < 0)
    torch.testing.assert_close(own[:, 6:9].norm(dim=-1), torch.ones(2))
    assert torch.all(own[:, 8] > 0.8)
    # The other label is to the right of label 0 (u increases).
    lab = neigh[0, neigh[0, :, 0] == 0][0]
    assert lab[1] > 0


def test_residual_variant_with_zero_correction_is_the_force_baseline():
    from rllabel.baselines.force import TUNED, ForceBaseline
    from rllabel.evaluation.quick import run_quick
    from rllabel.envs.factory import make_world

    scenes = [line_scene(4, spacing=0.8, seed=s) for s in range(2)]

    class Zero:
        output, control_period, square_half, name = "action", 5, None, "zero"

        def reset(self, b, m):
            pass

        def __call__(self, obs, view):
            return np.zeros(view.offsets.shape)

    res = run_quick(make_world(scenes, "court", env_config("nba", residual_force="nba")), Zero(), [0, 1])
    base = run_quick(make_world(scenes, "court", env_config("nba")), ForceBaseline(env_config("nba"), TUNED["nba"]), [0, 1])
    np.testing.assert_allclose(res["OCC"], base["OCC"])
    np.testing.assert_allclose(res["DIST_m"], base["DIST_m"])
    env = LabelPlacementEnv(scenes, "court", env_config("nba", residual_force="nba"), num_envs=2)
    check_env_specs(env)
    assert env.observation_spec["agents", "observation", "own"].shape[-1] == 56


def test_k_d_tree_neighbours_equal_the_all_pairs_ones():
    """Large single scenes (a deployed placer) take the k-d tree path; it finds the same K nearest."""
    from rllabel.envs.observations import KD_TREE_MIN_LABELS, _nearest_dense, _nearest_kd

    rng = np.random.default_rng(3)
    n = KD_TREE_MIN_LABELS * 3
    p_l, p_o = rng.uniform(0, 1, (1, n, 3)), rng.uniform(0, 1, (1, n, 3))
    present = rng.random((1, n)) > 0.2
    a, ma = _nearest_dense(p_l, p_o, present, 15, 16 / 9)
    b, mb = _nearest_kd(p_l, p_o, present, 15, 16 / 9)
    assert (ma == mb).all()
    for j in np.flatnonzero(present[0]):
        assert set(a[0, j][ma[0, j]]) == set(b[0, j][mb[0, j]])
        assert j not in b[0, j][mb[0, j]] and j + n not in b[0, j][mb[0, j]]


def test_reward_counts_a_label_covering_its_own_object_as_the_authors_reward_does():
    """An object 6 m in front of the court centre (nearer the camera): its label pulled towards the camera hides
    it. The authors' reward (box cast that skips only the label's own panel) penalises that; the metrics do not
    count the own object, and neither does the reward with ``count_own_object`` off."""
    pos = np.zeros((51, 1, 2))
    pos[..., 1] = -6.0
    scene = Trajectories(pos, np.ones((51, 1), bool), 0.04, ("a",))
    base = env_config("nba")
    rewards = {}
    for own in (True, False):
        world = make_world([scene], "court", replace(base, reward=replace(base.reward, count_own_object=own)))
        for dy in (-1.2, 0.0):
            world.reset(scene_ids=[0])
            world.physics.set_labels(np.arange(1), np.array([[[0.0, dy]]]), np.zeros((1, 1, 2)))
            result = world.step(np.zeros((1, world.num_slots, 2)))
            rewards[own, dy] = float(result.reward_occlusion[0, 0])
            assert not (world.last.first_hit >= 0).any()  # the metric's rays never count the own object
    steps = base.physics_steps_per_decision
    assert rewards[True, -1.2] == pytest.approx(-base.reward.occlusion_penalty * steps)
    assert rewards[True, 0.0] == rewards[False, -1.2] == rewards[False, 0.0] == pytest.approx(
        base.reward.occlusion_bonus * steps)
    assert env_config("nba").reward.count_own_object  # the faithful default


def _overlap_world(positions):
    """One frame of objects at ``positions`` [M, 2] (m) with the overlap feature on."""
    pos = np.repeat(np.asarray(positions, float)[None], 30, 0)
    traj = Trajectories(pos, np.ones(pos.shape[:2], bool), 0.04, tuple(f"o{i}" for i in range(len(positions))))
    cfg = env_config("nba")
    world = make_world([traj], "court", replace(cfg, observation=replace(cfg.observation, overlap=True)))
    return world, world.reset(scene_ids=[0])


def _label_overlap(obs, i):
    """Label i's overlap value with the other label (the neighbour with type 0)."""
    neigh, mask = obs.neighbours[0, i], obs.neighbour_mask[0, i]
    return float(neigh[mask & (neigh[:, 0] == 0), 13][0])


def test_overlap_feature_says_which_label_covers_which():
    """Off by default (the authors' 13 values); on, a 14th value per neighbour whose sign says who is in front."""
    assert _env([line_scene(2)], num_envs=1).observation_spec["agents", "observation", "neighbours"].shape[-1] == 13
    # Apart on screen: no overlap with anything.
    world, obs = _overlap_world([[-1.0, 0.0], [1.0, 0.0]])
    assert obs.neighbours.shape[-1] == 14 and np.all(obs.neighbours[..., 13] == 0)
    # Object 1 a little behind object 0 (the camera looks along +y): label 1 is covered by label 0.
    world, obs = _overlap_world([[0.0, 0.0], [0.0, 0.3]])
    behind, front = _label_overlap(obs, 1), _label_overlap(obs, 0)
    assert 0.2 < behind < 1.0 and -1.0 < front < -0.2
    world.step(np.zeros((1, world.num_slots, 2)))
    assert world._covered(world.last.first_hit)[0, -1].tolist() == [0, 1]  # the rays agree on who is behind
    # Moving the back object sideways shrinks the share, to nothing once the panels are a width apart.
    shares = [_label_overlap(_overlap_world([[0.0, 0.0], [dx, 0.3]])[1], 1) for dx in (0.0, 0.3, 0.6, 1.2)]
    assert shares[0] > shares[1] > shares[2] > 0 and shares[3] == 0
    # Identical rectangles overlap completely.
    assert abs(_label_overlap(_overlap_world([[0.0, 0.0], [0.0, 0.0]])[1], 1)) == pytest.approx(1.0)
