"""NBA loaders on the real files and on a hand-written raw SportVU log."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rllabel.data import nba, scene_stats
from rllabel.data.nba import load_nba_scenes_csv, load_sportvu_json, load_sportvu_player_csvs
from rllabel.errors import DataError

from sportvu_fixture import sportvu_log


@pytest.fixture(scope="module")
def paper_scenes(nba_csv):
    return load_nba_scenes_csv(nba_csv)


@pytest.fixture(scope="module")
def quarter(pos_data_dir):
    return load_sportvu_player_csvs(pos_data_dir)


def test_paper_scenes_shape_names_and_teams(paper_scenes):
    assert len(paper_scenes) == 26
    for k, sc in enumerate(paper_scenes):
        assert sc.positions.shape == (376, 10, 2) and sc.present.all() and sc.dt == 0.04
        assert sc.names == nba.paper_lineup(k) and sc.ids == sc.names
        assert set(sc.teams) == {"GSW", "CLE"} and sc.teams.count("GSW") == 5
        assert sc.meta["scene"] == k
    assert paper_scenes[0].names[3] == "Stephen Curry" and paper_scenes[0].teams[3] == "GSW"
    assert paper_scenes[20].names[0] == "Andre Iguodala" and paper_scenes[25].names[9] == "Tristan Thompson"


def test_paper_table1_exact(paper_scenes):
    st = scene_stats(paper_scenes)
    assert st["scenes"] == 26
    assert round(st["avg_max_objects"], 2) == 10.0
    assert round(st["avg_speed"], 2) == 1.88 and round(st["avg_speed"], 3) == 1.879
    assert round(st["avg_distance"], 2) == 28.19 and round(st["avg_distance"], 3) == 28.187


def test_player_csvs_quarter(quarter):
    assert quarter.num_frames == 18140 and quarter.dt == 0.04
    assert quarter.num_objects == 18  # 22 files minus the 4 who did not play in Q1; ball excluded
    assert "ball" not in quarter.ids
    assert set(quarter.meta["never_present"]) == {"Ian Clark", "James Michael McAdoo", "Leandro Barbosa",
                                                  "Marreese Speights"}
    assert dict(zip(quarter.names, quarter.teams))["LeBron James"] == "CLE"
    assert dict(zip(quarter.names, quarter.teams))["Klay Thompson"] == "GSW"
    counts = quarter.present.sum(axis=1)
    assert (counts == 10).sum() == 18130 and counts.max() == 12
    clock = quarter.meta["game_clock"]
    assert clock.shape == (18140,) and clock[0] == 720.0 and abs(clock[-1] - 0.02) < 1e-9
    pos = quarter.positions[quarter.present]
    assert np.all(np.abs(pos[:, 0]) < 16) and np.all(np.abs(pos[:, 1]) < 9)  # centred metres, a little out of bounds


def test_player_csvs_names_match_paper_scenes(paper_scenes, quarter):
    """The paper's scenes are exact row ranges of pos_data: this pins the player_idx -> name table."""
    for sc in paper_scenes:
        r = sc.meta["pos_data_start_row"]
        for j, name in enumerate(sc.names):
            col = quarter.ids.index(name)
            np.testing.assert_allclose(quarter.positions[r : r + 376, col], sc.positions[:, j], atol=1e-12)


def test_player_csvs_ball_and_clean_prefix(pos_data_dir):
    with_ball = load_sportvu_player_csvs(pos_data_dir, include_ball=True)
    assert "ball" in with_ball.ids and with_ball.num_objects == 19
    clean = load_sportvu_player_csvs(pos_data_dir, prefix="clean_pos_data_")
    assert clean.num_frames == 9519 and clean.num_objects == 10 and clean.present.all()


def test_raw_archive_without_moments_is_a_clear_error(raw_7z):
    with pytest.raises(DataError, match=r"01\.23\.2016\.CHI\.at\.CLE\.7z.*466 events but no moments \(tracking data\)"):
        load_sportvu_json(raw_7z)


def _check_fixture_runs(runs):
    assert len(runs) == 1, "overlapping events must be merged into one run"
    run = runs[0]
    assert run.num_frames == 400 and run.num_objects == 10 and run.present.all()
    assert run.ids[:5] == ("100", "101", "102", "103", "104") and run.names[0] == "Vis V0"
    assert run.teams == ("VIS",) * 5 + ("HOM",) * 5
    # feet -> metres with the authors' offset: player 100 starts at (20 ft, 10 ft)
    np.testing.assert_allclose(run.positions[0, 0], [0.3048 * 20 - 14, 0.3048 * 10 - 7])
    np.testing.assert_allclose(run.positions[1, 0, 0] - run.positions[0, 0, 0], 0.3048 * 0.04)
    np.testing.assert_allclose(np.diff(run.meta["game_clock"]), -0.04, atol=0.006)
    assert run.meta["gameid"] == "0000000001"


def test_raw_json_moments(sportvu_json):
    _check_fixture_runs(load_sportvu_json(sportvu_json))


def test_raw_7z_moments(sportvu_7z):
    _check_fixture_runs(load_sportvu_json(sportvu_7z))


def test_raw_json_ball_and_gap(write):
    runs = load_sportvu_json(write("g.json", json.dumps(sportvu_log(gap_after=199))))
    assert [r.num_frames for r in runs] == [200, 195]
    with_ball = load_sportvu_json(write("b.json", json.dumps(sportvu_log())), include_ball=True)[0]
    assert with_ball.ids[-1] == "ball" and with_ball.num_objects == 11


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d["events"][0]["moments"][3].__setitem__(5, "oops"), r"event '1', moment 3: expected \[quarter"),
    (lambda d: d["events"][0]["moments"][4][5][2].__setitem__(2, "x"), r"event '1', moment 4: non-numeric"),
    (lambda d: d.pop("events"), r"not a SportVU game log"),
])
def test_raw_json_malformed(write, mutate, message):
    doc = sportvu_log(num_moments=20)
    mutate(doc)
    with pytest.raises(DataError, match=r"bad\.json.*" + message):
        load_sportvu_json(write("bad.json", json.dumps(doc)))


def test_raw_json_invalid_and_bad_archive(write):
    with pytest.raises(DataError, match=r"cut\.json: not valid JSON"):
        load_sportvu_json(write("cut.json", json.dumps(sportvu_log(20))[:-40]))
    with pytest.raises(DataError, match=r"junk\.7z: not a readable 7z archive"):
        load_sportvu_json(write("junk.7z", "this is not an archive"))
    with pytest.raises(DataError, match=r"nan\.json.*non-finite"):
        load_sportvu_json(write("nan.json", json.dumps(sportvu_log(20)).replace("20.0, 10.0", "NaN, 10.0", 1)))
