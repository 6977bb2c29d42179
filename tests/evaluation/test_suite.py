"""The unseen suite: its committed file, its scene builders, its command line and its table.

What a user relies on: the same command measures the same scenes everywhere (the file fixes them), the test and
validation parts never share a scene, a viewpoint entry changes the camera and nothing else, a density entry adds
objects without touching the scene's own, and bad input is one line with exit status 2.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from rllabel.evaluation import suite as S
from tests.conftest import require_real_data


@pytest.fixture(scope="module")
def unseen():
    return S.load_suite("unseen")


def _entry(suite, name):
    return next(e for e in suite.entries if e.name == name)


# ------------------------------------------------------------------------------------------------ the suite file

def test_the_committed_file_fixes_the_entries_and_their_parameters(unseen):
    by = {e.name: e for e in unseen.entries}
    assert unseen.name == "unseen" and unseen.interval == "t" and len(by) == len(unseen.entries) == 33
    for data in ("nba", "stu"):
        views = [e for e in unseen.entries if e.build == "viewpoint" and e.params["dataset"] == data]
        test = [e for e in views if e.part == "test"]
        assert all(e.win and e.params["scenes"] == "test" for e in test)
        assert sorted(e.params.get("yaw", 0.0) for e in test if "yaw" in e.params) == [-30.0, -15.0, 15.0, 30.0]
        assert sorted(e.params["pitch"] for e in test if "pitch" in e.params) == [-10.0, 10.0]
        assert sorted(e.params["distance"] for e in test if "distance" in e.params) == [-2.0, 3.0]
        val = [e for e in views if e.part == "val"]
        assert sorted(e.params["yaw"] for e in val) == [-22.5, 22.5]
        assert all(not e.win and e.params["scenes"] == "val" for e in val)
        dense = [e for e in unseen.entries if e.build == "density" and e.params["dataset"] == data]
        assert sorted(e.params["factor"] for e in dense) == [1.5, 2.0] and all(e.win and e.part == "test" for e in dense)
    assert by["eth"].win and by["eth"].part == "test" and by["eth-val"].part == "val"
    synth = [e for e in unseen.entries if e.build == "synthetic"]
    assert [e.params["objects"] for e in synth] == [4, 10, 20, 40] and not any(e.win for e in synth)
    folds = [e for e in unseen.entries if e.build == "fold"]
    assert not any(e.win for e in folds)
    assert sorted(k for e in folds for k in e.params["scenes"]) == list(range(26))  # a partition of STU
    assert {e.params["recording"]: min(e.params["scenes"]) for e in folds} == {
        "students003": 0, "students001": 14, "uni_examples": 25}


def test_eth_validation_and_test_windows_are_disjoint_in_time(unseen):
    val, test = _entry(unseen, "eth-val").params["windows"], _entry(unseen, "eth").params["windows"]
    assert not set(val) & set(test)
    frames = lambda starts: {f for s in starts for f in range(s, s + 376)}
    assert not frames(val) & frames(test)


def test_parts_select_entries_and_an_unknown_part_or_entry_is_refused(unseen):
    assert {e.part for e in unseen.select("test")} == {"test"}
    assert {e.part for e in unseen.select("val")} == {"val"}
    assert len(unseen.select("all")) == len(unseen.entries)
    with pytest.raises(S.SuiteError, match="unknown suite part 'train'"):
        unseen.select("train")
    with pytest.raises(S.SuiteError, match="no entry 'nope'"):
        unseen.select("test", ["nope"])


BAD_FILES = {
    "not toml": ("format = 1\n[[entry]\n", "not valid TOML"),
    "no format": ('[[entry]]\nname = "a"\npart = "test"\nwin = true\nbuild = "synthetic"\nobjects = 4\nseeds = [1]\n',
                  "'format = 1' is missing"),
    "no entries": ("format = 1\n", "no \\[\\[entry\\]\\] tables"),
    "bad part": ('format = 1\n[[entry]]\nname = "a"\npart = "train"\nwin = true\nbuild = "synthetic"\nobjects = 4\n'
                 'seeds = [1]\n', "part must be"),
    "no win": ('format = 1\n[[entry]]\nname = "a"\npart = "test"\nbuild = "synthetic"\nobjects = 4\nseeds = [1]\n',
               "lacks win"),
    "unknown build": ('format = 1\n[[entry]]\nname = "a"\npart = "test"\nwin = true\nbuild = "magic"\n', "unknown build"),
    "unknown key": ('format = 1\n[[entry]]\nname = "a"\npart = "test"\nwin = true\nbuild = "synthetic"\nobjects = 4\n'
                    'seeds = [1]\nyaw = 3\n', "unknown key 'yaw'"),
    "bad value": ('format = 1\n[[entry]]\nname = "a"\npart = "test"\nwin = true\nbuild = "density"\ndataset = "nba"\n'
                  'factor = 0.5\nmerge = [[0, 13]]\n', "bad value for 'factor'"),
    "twice": ('format = 1\n' + '[[entry]]\nname = "a"\npart = "test"\nwin = false\nbuild = "synthetic"\nobjects = 4\n'
              'seeds = [1]\n' * 2, "given twice"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_a_malformed_suite_file_is_one_clear_error(tmp_path, case):
    text, message = BAD_FILES[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(S.SuiteError, match=message) as err:
        S.load_suite(str(path))
    assert "\n" not in str(err.value)


def test_the_cli_refuses_an_unknown_suite_a_malformed_file_and_an_unknown_part(tmp_path, capsys):
    from rllabel.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("format = 1\n")
    cases = [(["--suite", "nope"], "unknown suite 'nope'"), (["--suite", str(bad)], "no [[entry]] tables"),
             (["--suite", "unseen", "--part", "train"], "unknown suite part 'train'"),
             (["--suite", "unseen", "--entries", "nope"], "no entry 'nope'")]
    for args, message in cases:
        out = tmp_path / "out"
        assert main(["eval", *args, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("rllabel: error:") and message in err and "\n" not in err, err
        assert not out.exists()  # refused before anything is written


# ------------------------------------------------------------------------------------------------- the builders

def test_synthetic_entries_have_the_stated_object_counts(unseen):
    for e in (x for x in unseen.entries if x.build == "synthetic"):
        built = S.build_entry(e)
        scenes = [built.dataset.scenes[i] for i in built.dataset.splits["test"]]
        assert len(scenes) == len(e.params["seeds"]) and built.dataset.kind == "court"
        assert all(s.num_objects == e.params["objects"] and s.present.all() for s in scenes)
    again = S.build_entry(_entry(unseen, "synthetic-10")).dataset.scenes[0]  # a pure function of the file
    assert np.array_equal(again.positions, S.build_entry(_entry(unseen, "synthetic-10")).dataset.scenes[0].positions)


def _camera(built):
    from rllabel.envs import config_for
    from rllabel.envs.factory import make_world

    ds = built.dataset
    scene = ds.scenes[ds.splits[built.split][0]]
    world = make_world([scene], ds.kind, config_for(ds, **built.overrides))
    world.reset(scene_ids=np.array([0]))
    return world.camera.pos[0].copy(), world.camera.rot[0].copy()


def test_viewpoints_change_the_camera_and_nothing_else(unseen):
    require_real_data("nba")
    from rllabel.data import load_dataset
    from rllabel.envs import config_for
    from rllabel.geometry.camera import DEFAULT_POS, head_rotation

    nba = load_dataset("nba")
    cams = {}
    for name in ("nba-yaw-30", "nba-pitch+10", "nba-near2", "nba-far3", "nba-yaw+22.5"):
        built = S.build_entry(_entry(unseen, name))
        ds = built.dataset
        assert all(a is b for a, b in zip(ds.scenes, nba.scenes)) and len(ds.scenes) == len(nba.scenes)
        assert ds.splits == nba.splits  # the very same scenes and splits
        cfg, base = config_for(ds, **built.overrides), config_for(nba)
        changed = {k for k, v in cfg.to_dict().items() if v != base.to_dict()[k]}
        assert changed <= {"yaw_range", "pitch_range", "view_distance"} and changed
        cams[name] = _camera(built)
    look = np.array([0.0, -1.0, 0.0])  # where the authors' 45-degree line of sight meets the ground
    pos, rot = cams["nba-yaw-30"]
    assert np.allclose(pos, DEFAULT_POS) and np.allclose(rot, head_rotation(-30.0, 45.0))
    pos, rot = cams["nba-pitch+10"]
    assert np.allclose(pos, DEFAULT_POS) and np.allclose(rot, head_rotation(0.0, 55.0))
    for name, d in (("nba-near2", -2.0), ("nba-far3", 3.0)):
        pos, rot = cams[name]
        assert np.allclose(rot, head_rotation(0.0, 45.0))
        assert np.isclose(np.linalg.norm(pos - look), np.linalg.norm(np.array(DEFAULT_POS) - look) + d)
    assert _entry(unseen, "nba-yaw+22.5").part == "val"
    assert S.build_entry(_entry(unseen, "nba-yaw+22.5")).split == "val"
    # The default task is the authors' camera, exactly.
    assert config_for(nba).view_distance == 0.0 and _camera(S.Built(nba, "test"))[0].tolist() == list(DEFAULT_POS)


def test_density_scenes_add_other_test_objects_with_new_ids_and_keep_the_originals(unseen):
    require_real_data("nba")
    from rllabel.data import load_dataset

    nba = load_dataset("nba")
    for name, factor in (("nba-dense1.5x", 1.5), ("nba-dense2x", 2.0)):
        e = _entry(unseen, name)
        ds = S.build_entry(e).dataset
        assert ds.splits["test"] == nba.splits["test"]
        for scene_id, donor in e.params["merge"]:
            merged, own, other = ds.scenes[scene_id], nba.scenes[scene_id], nba.scenes[donor]
            added = merged.num_objects - own.num_objects
            assert merged.num_objects == int(factor * own.num_objects) and len(set(merged.ids)) == merged.num_objects
            assert merged.ids[:own.num_objects] == own.ids and np.array_equal(merged.positions[:, :own.num_objects], own.positions)
            assert np.array_equal(merged.positions[:, own.num_objects:], other.positions[:, :added])
            assert all(i.endswith(f"@{donor}") for i in merged.ids[own.num_objects:])
        train = ds.splits["train"][0]
        assert ds.scenes[train] is nba.scenes[train]  # scenes outside the entry untouched
    assert S.added_count(17, 1.5) == 9 and S.added_count(38, 2.0) == 38


def test_stu_density_and_folds(unseen):
    require_real_data("ucy")
    from rllabel.data import load_dataset

    stu = load_dataset("stu")
    e = _entry(unseen, "stu-dense2x")
    ds = S.build_entry(e).dataset
    for scene_id, *_ in e.params["merge"]:
        n = stu.scenes[scene_id].num_objects
        assert ds.scenes[scene_id].num_objects == 2 * n and len(set(ds.scenes[scene_id].ids)) == 2 * n
    for e in (x for x in unseen.entries if x.build == "fold"):
        built = S.build_entry(e)
        assert built.dataset.splits["test"] == e.params["scenes"] and built.dataset.kind == "campus"
        assert {built.dataset.scenes[k].meta["recording"] for k in e.params["scenes"]} == {e.params["recording"]}


def test_eth_windows_are_the_files_windows(unseen):
    require_real_data("eth")
    from rllabel.data import data_root, load_dataset

    whole = load_dataset(str(data_root() / "eth" / "biwi_eth.txt"))
    starts = sorted(s.meta["start_frame"] for s in whole.scenes)
    val, test = S.build_entry(_entry(unseen, "eth-val")), S.build_entry(_entry(unseen, "eth"))
    assert sorted(_entry(unseen, "eth-val").params["windows"] + _entry(unseen, "eth").params["windows"]) == starts
    assert val.dataset.kind == test.dataset.kind == "campus" and (val.split, test.split) == ("val", "test")
    got = [test.dataset.scenes[i].meta["start_frame"] for i in test.dataset.splits["test"]]
    assert got == _entry(unseen, "eth").params["windows"]


# ---------------------------------------------------------------------------------------------- end to end

def test_a_suite_run_writes_each_entry_suite_json_and_the_table(tmp_path, capsys):
    require_real_data("ucy")
    from rllabel.cli import main

    out = tmp_path / "suite"
    code = main(["eval", "--suite", "unseen", "--entries", "synthetic-4,stu-fold-uni_examples", "--methods", "no",
                 "--frame", "aim", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((out / "suite.json").read_text())
    assert summary["meta"]["frame"] == "aim"  # and every entry's task records it
    assert json.loads((out / "synthetic-4" / "metrics.json").read_text())["meta"]["config"]["observation"]["frame"] == "aim"
    assert [e["name"] for e in summary["entries"]] == ["synthetic-4", "stu-fold-uni_examples"] and not summary["pending"]
    synth, fold = summary["entries"]
    assert synth["methods"]["no"]["INT"] == 0.0 and synth["methods"]["no"]["DIST_m"] == 0.0  # labels never move
    assert synth["methods"]["no"]["OCC"] > 0 and fold["profile"] == "stu" and synth["profile"] == "nba"
    assert (out / "synthetic-4" / "metrics.json").is_file() and (out / "stu-fold-uni_examples" / "per_scene.csv").is_file()
    md = (out / "suite.md").read_text()
    assert "| synthetic-4 | test | diagnostic | 3 | no | " in md and "| stu-fold-uni_examples | test | diagnostic | 1 | no |" in md


def test_a_policy_of_the_other_kind_is_marked_not_applicable(unseen):
    from rllabel.resources import shipped_policy

    court = S.build_entry(_entry(unseen, "synthetic-4")).dataset
    campus = replace(court, kind="campus")
    nba = ("other", "rl", str(shipped_policy("nba")))
    assert S.not_applicable(nba, court) is None
    assert "cannot run" in S.not_applicable(nba, campus)
    assert "is missing" in S.not_applicable(("rl", "rl", "/nonexistent.pt"), court)


def test_paired_intervals_are_over_per_scene_differences():
    per = {"a": {0: {"OCC": 0.1, "INT": 0.0}, 1: {"OCC": 0.2, "INT": 0.1}, 2: {"OCC": 0.3, "INT": 0.0}},
           "force": {0: {"OCC": 0.2, "INT": 0.0}, 1: {"OCC": 0.3, "INT": 0.1}, 2: {"OCC": 0.4, "INT": 0.0}}}
    p = S.paired(per, "a", "force")
    assert p["scenes"] == 3 and np.isclose(p["OCC"]["mean"], -0.1)
    assert np.allclose(p["OCC"]["ci95"], [-0.1, -0.1])  # a constant difference has a zero-width interval
    summary = {"suite": "x", "part": "test", "methods": ["a", "force"], "pending": [], "entries": [
        {"name": "e", "part": "test", "win": True, "scenes": [0, 1, 2], "not_applicable": {"authors": "no model"},
         "methods": {m: {"OCC": 0.2, "INT": 0.03, "DIST_m": 1.0} for m in ("a", "force")},
         "paired": {"a": {"force": p}, "force": {}}}]}
    md = S.format_suite(summary)
    assert "-0.100 [-0.100, -0.100]" in md and "| e | test | yes | 3 | authors | n/a: no model |" in md
    assert "a vs force: OCC and INT both lower on 0 of 1" in md  # INT is level, not lower


def test_the_report_shows_a_suite_folders_table(tmp_path):
    from rllabel.evaluation.report import ReportOptions, build_report

    folder = tmp_path / "suite"
    folder.mkdir()
    summary = {"suite": "unseen", "part": "test", "methods": ["no", "force"], "pending": ["nba-far3"], "entries": [
        {"name": "nba-yaw-30", "part": "test", "win": True, "scenes": [0, 13], "not_applicable": {},
         "methods": {"no": {"OCC": 0.261, "INT": 0.0, "DIST_m": 0.0}, "force": {"OCC": 0.135, "INT": 0.033, "DIST_m": 4.3}},
         "paired": {"no": {"force": {"scenes": 2, "OCC": {"mean": 0.126, "ci95": [0.015, 0.236]},
                                     "INT": {"mean": -0.033, "ci95": [-0.06, -0.005]}}}, "force": {}}}]}
    (folder / "suite.json").write_text(json.dumps(summary))
    build_report([str(folder)], tmp_path / "report", options=ReportOptions(render=False, progress=False), log=lambda s: None)
    md = (tmp_path / "report" / "report.md").read_text()
    assert "Suite unseen (test part" in md and "| nba-yaw-30 | test | yes | 2 | no | 0.261 | 0.000 | +0.00 | +0.126 [+0.015, +0.236]" in md
    assert "| nba-far3 |" in md and "not run" in md
    assert "nba-yaw-30" in (tmp_path / "report" / "index.html").read_text()
    (folder / "suite.json").write_text("{}")
    from rllabel.errors import RLLabelError

    with pytest.raises(RLLabelError, match="not a suite summary"):
        build_report([str(folder)], tmp_path / "report2", options=ReportOptions(render=False, progress=False))
