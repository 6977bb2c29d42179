"""Procedural scenes: deterministic, valid, within their parameter ranges, and never a recorded or suite scene."""

from __future__ import annotations

import tomllib
from importlib import resources

import numpy as np
import pytest

from rllabel.data import load_dataset, scene_stats
from rllabel.data.augment import augment_train_split, training_scenes
from rllabel.data.procedural import ProceduralParams, procedural_dataset, procedural_scenes
from rllabel.data.synthetic import CAMPUS_SIZE, COURT_SIZE, synthetic_campus, synthetic_court, synthetic_scene
from rllabel.data.trajectories import check_motion
from rllabel.errors import RLLabelError

N = 40  # scenes per kind for the statistical checks (the thresholds hold for all twelve seeds tried, 1-90)
SEED = 3


@pytest.fixture(scope="module")
def court():
    return procedural_scenes("court", N, seed=SEED)


@pytest.fixture(scope="module")
def campus():
    return procedural_scenes("campus", N, seed=SEED)


def _speeds(sc):
    """Per-frame speeds [T-1, N] (m/s), NaN where the object is not present in both frames."""
    v = np.linalg.norm(np.diff(sc.positions, axis=0), axis=-1) / sc.dt
    return np.where(sc.present[1:] & sc.present[:-1], v, np.nan)


def _still_runs(sc, j):
    """Lengths (frames) of the runs in which object j is present and does not move at all."""
    v = _speeds(sc)[:, j]
    still = np.concatenate([[False], v < 1e-9, [False]])
    edges = np.flatnonzero(np.diff(still.astype(int)))
    return edges[1::2] - edges[::2]


# --------------------------------------------------------------------------------------------------- determinism

@pytest.mark.parametrize("kind", ["court", "campus"])
def test_deterministic_per_seed(kind):
    a, b = procedural_scenes(kind, 3, seed=11), procedural_scenes(kind, 3, seed=11)
    assert all(np.array_equal(x.positions, y.positions) and np.array_equal(x.present, y.present)
               and x.ids == y.ids for x, y in zip(a, b))
    other = procedural_scenes(kind, 3, seed=12)
    assert all(x.positions.shape != y.positions.shape or not np.allclose(x.positions, y.positions)
               for x, y in zip(a, other))
    assert np.array_equal(procedural_scenes(kind, 5, seed=11)[2].positions, a[2].positions)  # k independent of count


# ------------------------------------------------------------------------------------------------------ validity

@pytest.mark.parametrize("kind", ["court", "campus"])
def test_every_scene_valid(kind, court, campus):
    scenes = court if kind == "court" else campus
    for sc in scenes:
        assert sc.num_frames == 376 and sc.dt == 0.04 and sc.meta["procedural"] == kind
        half = np.asarray(sc.meta["size"]) / 2
        assert np.isfinite(sc.positions).all()
        assert (np.abs(sc.positions[sc.present]) <= half + 1e-9).all()
        assert (sc.positions[~sc.present] == 0).all()
        assert len(set(sc.ids)) == sc.num_objects and sc.present.any(axis=0).all()
        for j in range(sc.num_objects):  # each object is present for one contiguous stretch
            assert np.count_nonzero(np.diff(sc.present[:, j].astype(int))) <= 2
        check_motion(sc)  # no jump faster than 20 m/s
        assert np.nanmax(_speeds(sc)) < 12.0
    if kind == "court":
        assert all(sc.present.all() for sc in scenes)
    else:
        assert any(sc.present[0].sum() < sc.num_objects and (~sc.present[-1]).any() for sc in scenes)


def test_extent_randomised_within_range(court, campus):
    for scenes, base in ((court, COURT_SIZE), (campus, CAMPUS_SIZE)):
        scale = np.array([np.asarray(sc.meta["size"]) / base for sc in scenes])
        assert (scale >= 0.7 - 1e-9).all() and (scale <= 1.3 + 1e-9).all()
        assert scale.min() < 0.8 and scale.max() > 1.2 and abs(np.corrcoef(scale.T)[0, 1]) < 0.6
        # objects use the area they are given: the bounding box of all positions follows the drawn size
        spread = np.array([np.ptp(sc.positions[sc.present], axis=0) / np.asarray(sc.meta["size"]) for sc in scenes])
        assert np.median(spread) > 0.7


# ----------------------------------------------------------------------------------------------- parameter ranges

def test_court_counts_and_speeds(court):
    counts = [sc.num_objects for sc in court]
    assert min(counts) >= 6 and max(counts) <= 14 and len(set(counts)) >= 7
    assert all(sc.meta["drawn"]["objects"] == sc.num_objects and len(sc.teams) == sc.num_objects for sc in court)
    for sc in court:
        target = sc.meta["drawn"]["speed"]
        assert 1.4 <= target <= 2.4
        assert scene_stats([sc])["avg_speed"] == pytest.approx(target, rel=0.08)  # measured: within 5.1 % over 200


def test_campus_counts_follow_the_drawn_target(campus):
    target = np.array([sc.meta["drawn"]["objects"] for sc in campus])
    mean_present = np.array([sc.present.sum(axis=1).mean() for sc in campus])
    assert (target >= 5).all() and (target <= 30).all() and np.ptp(target) > 18
    assert np.mean(mean_present / target) == pytest.approx(1.0, abs=0.2)
    assert np.corrcoef(target, mean_present)[0, 1] > 0.6  # 0.72-0.91 over eight seeds of 40 scenes
    assert max(sc.present.sum(axis=1).max() for sc in campus) <= 80


def test_campus_walking_speeds(campus):
    target = np.array([sc.meta["drawn"]["speed"] for sc in campus])
    walking = np.array([np.mean(v[v > 0.05]) for v in map(_speeds, campus)])  # stops left out
    assert (target >= 1.0).all() and (target <= 1.5).all()
    # each walk's speed varies about the scene's (+-0.2 m/s), so a scene of few walks may be off by more
    assert (np.abs(walking / target - 1) < 0.35).all() and np.mean(walking / target) == pytest.approx(1.0, abs=0.05)
    assert np.corrcoef(target, walking)[0, 1] > 0.7  # 0.83-0.94 over eight seeds of 40 scenes


def test_groups_walk_together(campus):
    groups = [(sc, g) for sc in campus for g in sc.meta["groups"]]
    assert len(groups) > 50 and {len(g) for _, g in groups} <= {2, 3, 4} and {len(g) for _, g in groups} >= {2, 4}
    medians = []
    for sc, g in groups:
        pairs = [(i, j) for i in g for j in g if i < j]
        for i, j in pairs:
            both = sc.present[:, i] & sc.present[:, j]
            gap = np.linalg.norm(sc.positions[both, i] - sc.positions[both, j], axis=-1)
            assert gap.max() < (len(g) - 1) * 0.7 + 1.5  # abreast, never drifting apart
        a, b = g[0], g[-1]  # the two ends of the row: their 1 s displacements point the same way
        both = sc.present[25:, a] & sc.present[:-25, a] & sc.present[25:, b] & sc.present[:-25, b]
        va = (sc.positions[25:, a] - sc.positions[:-25, a])[both]
        vb = (sc.positions[25:, b] - sc.positions[:-25, b])[both]
        moving = (np.linalg.norm(va, axis=1) > 0.5) & (np.linalg.norm(vb, axis=1) > 0.5)
        if moving.sum() > 25:
            cos = (va * vb).sum(1)[moving] / np.linalg.norm(va[moving], axis=1) / np.linalg.norm(vb[moving], axis=1)
            assert np.median(cos) > 0.8  # lower only while the row swings round a corner, or sways at a slow walk
            medians.append(np.median(cos))
    assert np.median(medians) > 0.98
    # the share of people walking in groups follows the drawn share
    share = [(sc.meta["drawn"]["group_share"], sum(map(len, sc.meta["groups"])) / sc.num_objects) for sc in campus]
    assert np.corrcoef(np.array(share).T)[0, 1] > 0.6  # 0.73-0.90 over eight seeds of 40 scenes
    solo = procedural_scenes("campus", 3, seed=3, params={"campus_group_share": [0.0, 0.0]})
    assert all(sc.meta["groups"] == () for sc in solo)


def test_stops_exist_and_last_as_drawn(campus):
    long_still = sum(int((_still_runs(sc, j) >= 50).any()) for sc in campus for j in range(sc.num_objects))
    assert long_still > 20  # people standing still for 2 s or more
    fixed = procedural_scenes("campus", 4, seed=5, params={"campus_stop_share": [1.0, 1.0],
                                                           "campus_stop_s": [3.0, 3.0]})
    runs = np.concatenate([_still_runs(sc, j) for sc in fixed for j in range(sc.num_objects)])
    runs = runs[runs > 5]
    assert len(runs) > 20 and runs.max() <= 76 and np.mean(np.abs(runs - 75) <= 1) > 0.5  # 3 s = 75 frames
    never = procedural_scenes("campus", 4, seed=5, params={"campus_stop_share": [0.0, 0.0]})
    assert all((_still_runs(sc, j) < 25).all() for sc in never for j in range(sc.num_objects))


def test_turns():
    def off_line(sc, j):
        p = sc.positions[sc.present[:, j], j]
        d = p[-1] - p[0]
        if len(p) < 50 or np.linalg.norm(d) < 3:
            return 0.0
        n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        return float(np.abs((p - p[0]) @ n).max())

    base = {"campus_group_share": [0.0, 0.0], "campus_stop_share": [0.0, 0.0]}
    straight = procedural_scenes("campus", 3, seed=2, params={**base, "campus_turns": [0, 0]})
    assert max(off_line(sc, j) for sc in straight for j in range(sc.num_objects)) < 0.2
    bent = procedural_scenes("campus", 3, seed=2, params={**base, "campus_turns": [2, 2]})
    assert np.mean([off_line(sc, j) > 1.0 for sc in bent for j in range(sc.num_objects)]) > 0.3


# ------------------------------------------------------------------------------------------------------ parameters

def test_params_refused_with_one_line():
    with pytest.raises(RLLabelError, match="unknown procedural scene parameter 'court_players'") as e:
        ProceduralParams.from_dict({"court_players": [6, 14]})
    assert "\n" not in str(e.value)
    for bad, words in (({"court_objects": [14, 6]}, "low <= high"), ({"court_objects": [6.5, 9]}, "whole numbers"),
                       ({"campus_speed": [1.0]}, "range"), ({"frames": 1}, "frames"),
                       ({"extent_scale": [0.5, 9.0]}, "extent_scale"), ({"campus_group_share": [0.2, 1.5]}, "<= 1")):
        with pytest.raises(RLLabelError, match=words) as e:
            ProceduralParams.from_dict(bad)
        assert "\n" not in str(e.value)
    with pytest.raises(RLLabelError, match="kind"):
        procedural_scenes("stadium", 1, seed=0)
    with pytest.raises(RLLabelError, match="number of procedural scenes"):
        procedural_scenes("court", -1, seed=0)
    with pytest.raises(RLLabelError, match="table of ranges"):
        procedural_scenes("court", 1, seed=0, params=[("court_objects", (6, 7))])
    with pytest.raises(RLLabelError, match="table of ranges"):
        ProceduralParams.from_dict(["court_objects"])


def test_params_are_honoured():
    p = ProceduralParams.from_dict({"frames": 100, "extent_scale": [1.0, 1.0], "court_objects": [20, 20]})
    assert p.court_objects == (20, 20) and p == ProceduralParams(frames=100, extent_scale=(1.0, 1.0),
                                                                 court_objects=(20, 20))
    sc = procedural_scenes("court", 1, seed=0, params=p)[0]
    assert sc.positions.shape == (100, 20, 2) and sc.meta["size"] == COURT_SIZE
    assert procedural_scenes("campus", 1, seed=0, params={"frames": 50})[0].num_frames == 50
    with pytest.raises(Exception):
        p.frames = 3  # frozen
    with pytest.raises(ValueError):
        sc.positions[0, 0] = 1.0  # read-only, like the data sets' scenes


# ----------------------------------------------------------------------------------------------------- data sets

@pytest.mark.parametrize("name", ["nba", "stu"])
def test_procedural_dataset_grows_train_only(name):
    ds = load_dataset(name)
    before = {k: list(v) for k, v in ds.splits.items()}
    more = procedural_dataset(ds, 5, seed=1)
    assert more.splits["val"] == before["val"] and more.splits["test"] == before["test"]
    assert more.splits["train"] == before["train"] + list(range(26, 31)) and len(more.scenes) == 31
    assert all(more.scenes[i] is ds.scenes[i] for i in range(26))
    assert all(sc.meta["procedural"] == ds.kind for sc in more.scenes[26:])
    assert ds.splits == before and len(ds.scenes) == 26  # the input data set is untouched
    assert procedural_dataset(ds, 0, seed=1) is ds


def test_training_scenes_hook():
    ds = load_dataset("nba")
    old = training_scenes(ds, "", ("mirror",))
    ref = augment_train_split(ds, ("mirror",))
    assert old.splits == ref.splits and all(np.array_equal(a.positions, b.positions)
                                            for a, b in zip(old.scenes, ref.scenes))
    mixed = training_scenes(ds, "", ("mirror",), procedural=4, procedural_seed=2,
                            procedural_params={"court_objects": [8, 8]})
    assert mixed.splits["train"][:-4] == old.splits["train"] and len(mixed.splits["train"]) == 32 + 4
    assert mixed.splits["val"] == ds.splits["val"] and mixed.splits["test"] == ds.splits["test"]
    assert all(sc.meta["procedural"] == "court" and sc.num_objects == 8 for sc in mixed.scenes[-4:])


def _track_keys(scenes):
    """One key per object track, (frames, rounded first position, rounded path length), to find any copy."""
    keys = set()
    for sc in scenes:
        for j in range(sc.num_objects):
            p = sc.positions[sc.present[:, j], j]
            keys.add((len(p), *np.round(p[0], 3), round(float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()), 3)))
    return keys


def _suite_synthetic_scenes():
    text = resources.files("rllabel.evaluation").joinpath("suites/unseen.toml").read_text()
    entries = [e for e in tomllib.loads(text)["entry"] if e["build"] == "synthetic"]
    assert entries
    return [synthetic_scene(e["objects"], seed=s) for e in entries for s in e["seeds"]]


def test_never_a_recorded_synthetic_or_suite_scene(court, campus, monkeypatch):
    others = (synthetic_court() + synthetic_campus() + _suite_synthetic_scenes()
              + load_dataset("nba").scenes + load_dataset("stu").scenes)
    assert not _track_keys(court + campus) & _track_keys(others)
    # the source reads no data: it works with every loader broken
    from rllabel.data import paths, registry

    def refuse(*a, **k):
        raise AssertionError("procedural scenes read data")

    monkeypatch.setattr(paths, "data_root", refuse)
    monkeypatch.setattr(registry, "load_dataset", refuse)
    assert np.array_equal(procedural_scenes("campus", 1, seed=3)[0].positions, campus[0].positions)


@pytest.mark.parametrize("kind, profile", [("court", "nba"), ("campus", "stu")])
def test_scenes_play_in_the_environment(kind, profile):
    from rllabel.envs.config import env_config
    from rllabel.envs.factory import make_world

    scenes = procedural_scenes(kind, 2, seed=7)
    world = make_world(scenes, kind, env_config(profile), seed=0)
    obs = world.reset()
    most = max(sc.present.sum(axis=1).max() for sc in scenes)
    assert most <= obs.agent_mask.shape[1] <= max(sc.num_objects for sc in scenes)  # a slot per label at once
    rng = np.random.default_rng(0)
    for _ in range(20):
        step = world.step(rng.uniform(-1, 1, obs.agent_mask.shape + (2,)))
        obs = world.obs
        assert np.isfinite(obs.self_features).all() and np.isfinite(np.asarray(step.reward)).all()
