"""load_dataset: named sets, splits, paths, the synthetic fall-back, caching; paths and Table 1 formatting."""

from __future__ import annotations

import json

import numpy as np
import pytest

import rllabel.data as data
from rllabel.data import Dataset, format_table1, load_dataset, scene_stats
from rllabel.data import registry
from rllabel.data.paths import ENV_VAR, PUBLIC_DATA_HINT, data_root
from rllabel.data.registry import default_splits
from rllabel.errors import DataError

from sportvu_fixture import sportvu_log


def _check_splits(ds: Dataset):
    idx = [i for name in ("train", "val", "test") for i in ds.splits[name]]
    assert sorted(idx) == list(range(len(ds.scenes))), "splits must be disjoint and cover every scene"
    assert set(ds.splits) == {"train", "val", "test"}


def test_nba_dataset_and_splits(root):
    ds = load_dataset("nba")
    assert (ds.name, ds.kind, ds.synthetic, ds.notice) == ("nba", "court", False, "")
    assert len(ds.scenes) == 26
    assert ds.splits["test"] == [0, 13, 15, 16, 21, 22] and ds.splits["val"] == [5, 10, 18, 24]
    assert len(ds.splits["train"]) == 16
    _check_splits(ds)
    st = scene_stats(ds.scenes)
    assert [st["scenes"], *(round(st[k], 2) for k in ("avg_max_objects", "avg_speed", "avg_distance"))] == [
        26, 10.0, 1.88, 28.19]
    assert ds.split("test")[0] is ds.scenes[0] and len(ds.split("all")) == 26


def test_stu_dataset_splits(root):
    ds = load_dataset("stu")
    assert (ds.name, ds.kind, ds.synthetic) == ("stu", "campus", False)
    assert ds.splits["test"] == [4, 8, 10, 12, 16, 25] and ds.splits["val"] == [1, 7, 14, 20]
    assert len(ds.splits["train"]) == 16
    _check_splits(ds)


def test_cache_shares_read_only_scenes(root):
    a, b = load_dataset("nba"), load_dataset("nba")
    assert a is not b and a.scenes is not b.scenes and a.scenes[0] is b.scenes[0]
    a.scenes.append(a.scenes[0])
    assert len(load_dataset("nba").scenes) == 26
    with pytest.raises(ValueError):
        a.scenes[0].positions[0, 0, 0] = 1.0


@pytest.mark.parametrize("kind", ["court", "campus"])
def test_synthetic_datasets(kind):
    ds = load_dataset(f"synthetic-{kind}")
    assert ds.kind == kind and ds.synthetic and len(ds.scenes) == 26
    assert {k: len(v) for k, v in ds.splits.items()} == {"train": 16, "val": 4, "test": 6}
    _check_splits(ds)


@pytest.mark.parametrize("name, kind", [("nba", "court"), ("stu", "campus")])
def test_missing_data_falls_back_to_synthetic(monkeypatch, name, kind):
    monkeypatch.setattr(registry, "data_root", lambda: None)
    ds = load_dataset(name)
    assert ds.synthetic and ds.kind == kind and len(ds.scenes) == 26
    assert "synthetic" in ds.notice and "no data folder" in ds.notice and "RLLABEL_DATA" in ds.notice
    assert "neilmj/BasketballData" in ds.notice and "ASportsV/RL-Label" in ds.notice
    _check_splits(ds)


def test_data_folder_without_the_file_falls_back(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV_VAR, str(tmp_path))
    ds = load_dataset("nba")
    assert ds.synthetic and "nba_full_split.csv does not exist" in ds.notice


def test_data_root_env_var(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV_VAR, str(tmp_path))
    assert data_root() == tmp_path
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "nope"))
    with pytest.raises(DataError, match="RLLABEL_DATA.*nope.*not a directory"):
        data_root()
    monkeypatch.delenv(ENV_VAR)
    found = data_root()
    from rllabel.data.download import default_dir

    assert found is None or found == default_dir() or (found.is_dir() and found.name == "data"
                                                        and found.parent.name == "shared")


def test_public_data_hint_names_the_sources():
    for needle in ("Crowds by Example", "neilmj/BasketballData", "sealneaward/nba-movement-data",
                   "ASportsV/RL-Label", "RLLABEL_DATA", "2015-12-25"):
        assert needle in PUBLIC_DATA_HINT


def test_package_exports():
    for name in ("Trajectories", "Dataset", "load_dataset", "scene_stats", "format_table1", "data_root"):
        assert hasattr(data, name)


def test_default_splits():
    for n in (1, 2, 3, 4, 10, 26, 39, 100):
        s = default_splits(n)
        assert sorted(s["train"] + s["val"] + s["test"]) == list(range(n)) and s["train"]
    s = default_splits(26)
    assert (len(s["train"]), len(s["val"]), len(s["test"])) == (16, 4, 6)
    assert default_splits(26) == s


@pytest.mark.parametrize("rel, kind, count", [
    ("nba/rl_label_processed/nba_full_split.csv", "court", 26),
    ("nba/cle_at_gsw_2015-12-25_q1", "court", 39),
    ("ucy/original_vsp/students003.vsp", "campus", 14),
    ("ucy/ethucy_meters", "campus", 44),
    ("ucy/ethucy_meters/students001.txt", "campus", 11),
    ("ucy/rl_label_processed/student_all.csv", "campus", 14),
])
def test_path_datasets(root, rel, kind, count):
    ds = load_dataset(str(root / rel))
    assert ds.kind == kind and not ds.synthetic and len(ds.scenes) == count
    assert all(sc.num_frames == 376 and sc.dt == pytest.approx(0.04) for sc in ds.scenes)
    _check_splits(ds)


def test_court_path_scenes_obey_the_nba_rules(root):
    ds = load_dataset(str(root / "nba" / "cle_at_gsw_2015-12-25_q1"))
    for sc in ds.scenes:
        assert sc.present.all() and sc.num_objects == 10
        steps = np.linalg.norm(np.diff(sc.positions, axis=0), axis=-1) / sc.dt
        assert steps.max() <= 12.0
        assert np.all(np.abs(np.diff(sc.meta["game_clock"]) + 0.04) <= 0.015 + 1e-9)


def test_path_sportvu_json_and_7z(sportvu_json, sportvu_7z):
    for p in (sportvu_json, sportvu_7z):
        ds = load_dataset(str(p))
        assert ds.kind == "court" and len(ds.scenes) == 1 and ds.scenes[0].num_objects == 10


def test_path_errors(tmp_path, write):
    with pytest.raises(DataError, match=r"no_such_file\.csv: no such file or folder"):
        load_dataset(str(tmp_path / "no_such_file.csv"))
    with pytest.raises(DataError, match=r"short\.json: holds no usable 15 s scene"):
        load_dataset(str(write("short.json", json.dumps(sportvu_log(100)))))
    with pytest.raises(DataError, match=r"notes\.md.*unknown trajectory format"):
        load_dataset(str(write("notes.md", "hello")))
    with pytest.raises(DataError, match="no dataset given"):
        load_dataset("  ")
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(DataError, match=r"empty_dir: no trajectory files"):
        load_dataset(str(tmp_path / "empty_dir"))


def test_format_table1():
    st = {"scenes": 26, "avg_max_objects": 10.0, "avg_speed": 1.8791, "avg_distance": 28.187}
    table = format_table1(st, "NBA")
    assert "| NBA (paper) | 26 | 10 | 1.88 | 28.19 |" in table
    assert "| NBA (rllabel) | 26 | 10.00 | 1.88 | 28.19 |" in table
    assert table.splitlines()[1] == "|---|---|---|---|---|"
    assert "n/a" in format_table1(st, "mine")
