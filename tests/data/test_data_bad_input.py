"""Every loader turns bad input into one DataError that names the file and says why."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.data import load_dataset
from rllabel.data.nba import load_nba_scenes_csv, load_sportvu_json, load_sportvu_player_csvs
from rllabel.data.ucy import load_ethucy_txt, load_rl_label_students_csv, load_vsp
from rllabel.errors import DataError


def _nba_text(scenes=1, players=2, steps=5, dy=-0.2):
    return "".join(f"{s},{p},{0.1 * t + p if steps < 100 else 0.02 * t + p - 4},{dy * t}\n" for s in range(scenes)
                   for p in range(players) for t in range(steps))


def _students_text(persons=2, steps=5):
    return "".join(f"{0.04 * 3 * n:.2f},{n},{0.1 * t},{0.05 * t}\n" for n in range(persons) for t in range(steps))


def _ethucy_text(peds=2, frames=4):
    return "".join(f"{10.0 * f}\t{p + 1.0}\t{1.0 + 0.4 * f}\t{2.0 + p}\n" for f in range(frames) for p in range(peds))


def _vsp_text():
    return ("2 - the number of splines\r\n"
            "2 - Num of control points\r\n"
            "10.000000 20.000000 0 -90.0 - (2D point, m_id)\r\n"
            "30.000000 20.000000 10 -90.0 - (2D point, m_id)\r\n"
            "3 - Num of control points\r\n"
            "-10.000000 0.000000 5 0.0 - (2D point, m_id)\r\n"
            "-10.000000 10.000000 15 0.0 - (2D point, m_id)\r\n"
            "-10.000000 30.000000 20 0.0 - (2D point, m_id)\r\n")


CSV_LOADERS = {
    "nba.csv": (load_nba_scenes_csv, _nba_text),
    "students.csv": (load_rl_label_students_csv, _students_text),
    "peds.txt": (load_ethucy_txt, _ethucy_text),
}


def test_small_valid_files_load(write):
    assert load_nba_scenes_csv(write("nba.csv", _nba_text()))[0].positions.shape == (5, 2, 2)
    st = load_rl_label_students_csv(write("students.csv", _students_text()))
    assert st.num_frames == 8 and st.present[3:, 1].all() and not st.present[:3, 1].any()
    eth = load_ethucy_txt(write("peds.txt", _ethucy_text()))
    assert eth.dt == pytest.approx(0.4) and eth.num_frames == 4
    vsp = load_vsp(write("a.vsp", _vsp_text()))
    assert vsp.num_frames == 21 and vsp.present[:11, 0].all() and not vsp.present[11:, 0].any()
    np.testing.assert_allclose(vsp.positions[5, 0], [20 * 0.0375, 20 * 0.025])


@pytest.mark.parametrize("name", sorted(CSV_LOADERS))
def test_truncated_last_line(write, name):
    loader, text = CSV_LOADERS[name]
    full = text()
    cut = full[: len(full) - 1 - len(full.rstrip("\n").rsplit("\n", 1)[1]) // 2]  # cut mid-row, inside field 2-3
    with pytest.raises(DataError, match=rf"{name}: line \d+: truncated row"):
        loader(write(name, cut))


@pytest.mark.parametrize("name", sorted(CSV_LOADERS))
def test_malformed_row(write, name):
    loader, text = CSV_LOADERS[name]
    lines = text().splitlines(keepends=True)
    sep = "\t" if name.endswith(".txt") else ","
    lines[2] = lines[2].rstrip("\n") + f"{sep}7\n"
    with pytest.raises(DataError, match=rf"{name}: line 3: malformed row, expected 4 fields"):
        loader(write(name, "".join(lines)))


@pytest.mark.parametrize("name", sorted(CSV_LOADERS))
def test_non_numeric_value(write, name):
    loader, text = CSV_LOADERS[name]
    lines = text().splitlines(keepends=True)
    sep = "\t" if name.endswith(".txt") else ","
    fields = lines[3].split(sep)
    fields[2] = "abc"
    lines[3] = sep.join(fields)
    with pytest.raises(DataError, match=rf"{name}: line 4: non-numeric value 'abc' in column"):
        loader(write(name, "".join(lines)))


@pytest.mark.parametrize("name", sorted(CSV_LOADERS))
@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "NaN"])
def test_non_finite_position(write, name, bad):
    loader, text = CSV_LOADERS[name]
    lines = text().splitlines(keepends=True)
    sep = "\t" if name.endswith(".txt") else ","
    fields = lines[1].rstrip("\n").split(sep)
    fields[3] = bad
    lines[1] = sep.join(fields) + "\n"
    with pytest.raises(DataError, match=rf"{name}: line 2: a non-finite value '{bad}' \(NaN or infinity\)"):
        loader(write(name, "".join(lines)))


@pytest.mark.parametrize("name", sorted(CSV_LOADERS) + ["a.vsp", "g.json"])
@pytest.mark.parametrize("content", ["", "\n\n  \n"])
def test_empty_file(write, name, content):
    loader = {"a.vsp": load_vsp, "g.json": load_sportvu_json}.get(name) or CSV_LOADERS[name][0]
    with pytest.raises(DataError, match=rf"{name}: (no data rows|the file is empty|not valid JSON)"):
        loader(write(name, content))


@pytest.mark.parametrize("loader", [load_nba_scenes_csv, load_rl_label_students_csv, load_ethucy_txt, load_vsp,
                                    load_sportvu_json])
def test_missing_file(tmp_path, loader):
    with pytest.raises(DataError, match=r"does_not_exist\.xyz: no such file"):
        loader(tmp_path / "does_not_exist.xyz")


def test_missing_folder(tmp_path):
    with pytest.raises(DataError, match=r"nowhere: no such folder"):
        load_sportvu_player_csvs(tmp_path / "nowhere")
    with pytest.raises(DataError, match=r"no pos_data_\*\.csv files"):
        load_sportvu_player_csvs(tmp_path)


def test_one_object_scene_loads(write):
    (sc,) = load_nba_scenes_csv(write("one.csv", _nba_text(players=1, steps=376)))
    assert sc.num_objects == 1 and sc.ids == ("player_0",) and sc.present.all()
    st = load_rl_label_students_csv(write("one_student.csv", _students_text(persons=1)))
    assert st.num_objects == 1
    ds = load_dataset(str(write("one_nba.csv", _nba_text(players=1, steps=376, dy=-0.02))))  # stays on the court
    assert len(ds.scenes) == 1 and ds.scenes[0].num_objects == 1 and ds.kind == "court"


def test_nba_scene_file_structure_errors(write):
    text = _nba_text(scenes=2, players=2, steps=4).splitlines(keepends=True)
    with pytest.raises(DataError, match=r"short\.csv: scene 1: player 1 has 3 rows but player 0 has 4"):
        load_nba_scenes_csv(write("short.csv", "".join(text[:-1])))
    shuffled = text[:4] + text[8:12] + text[4:8] + text[12:]
    with pytest.raises(DataError, match=r"mixed\.csv: line 9: rows of scene 0 are not contiguous"):
        load_nba_scenes_csv(write("mixed.csv", "".join(shuffled)))
    with pytest.raises(DataError, match=r"frac\.csv: line 1: scene_idx must be a whole number"):
        load_nba_scenes_csv(write("frac.csv", "0.5," + "".join(text)[2:]))


def test_player_csv_errors(tmp_path):
    folder = tmp_path / "game"
    folder.mkdir()
    head = "x_loc,y_loc,quarter,game_clock,shot_clock\n"
    rows = "".join(f"{10 + t},{20},1,{720 - 0.04 * t:.2f},\n" for t in range(5))
    (folder / "pos_data_A B.csv").write_text(head + rows)
    (folder / "pos_data_C D.csv").write_text(head + rows[: rows.rindex("\n", 0, -1) + 1])
    with pytest.raises(DataError, match=r"pos_data_C D\.csv: has 4 rows but pos_data_A B\.csv has 5"):
        load_sportvu_player_csvs(folder)
    (folder / "pos_data_C D.csv").write_text("x,y\n1,2\n")
    with pytest.raises(DataError, match=r"pos_data_C D\.csv: header 'x,y' lacks the column\(s\) x_loc, y_loc"):
        load_sportvu_player_csvs(folder)
    (folder / "pos_data_C D.csv").write_text(head + rows.replace("11,20", "11,zz"))
    with pytest.raises(DataError, match=r"pos_data_C D\.csv: line 3: non-numeric value 'zz' in column y_loc"):
        load_sportvu_player_csvs(folder)
    (folder / "pos_data_C D.csv").write_text(head + rows)
    tr = load_sportvu_player_csvs(folder)
    assert tr.ids == ("A B", "C D") and tr.teams == ("", "") and np.isnan(tr.meta["shot_clock"]).all()


def test_vsp_errors(write):
    text = _vsp_text()
    with pytest.raises(DataError, match=r"cut\.vsp: truncated file, spline 2 announces 3 control points"):
        load_vsp(write("cut.vsp", text[: text.rindex("-10.000000")]))
    with pytest.raises(DataError, match=r"few\.vsp: truncated file, 3 splines announced but only 2 found"):
        load_vsp(write("few.vsp", text.replace("2 - the number", "3 - the number")))
    with pytest.raises(DataError, match=r"back\.vsp: spline 2 \(line 5\): frame numbers do not increase"):
        load_vsp(write("back.vsp", text.replace(" 15 0.0", " 2 0.0")))
    with pytest.raises(DataError, match=r"nan\.vsp: line 7: a non-finite value 'nan'"):
        load_vsp(write("nan.vsp", text.replace("-10.000000 10.000000", "-10.000000 nan")))
    with pytest.raises(DataError, match=r"count\.vsp: line 1: expected the number of splines"):
        load_vsp(write("count.vsp", "many splines\r\n"))


def test_students_structure_errors(write):
    text = _students_text(persons=2)
    lines = text.splitlines(keepends=True)
    with pytest.raises(DataError, match=r"split\.csv: the rows of person_idx 0 are not contiguous"):
        load_rl_label_students_csv(write("split.csv", "".join(lines[:3] + lines[5:] + lines[3:5])))
    with pytest.raises(DataError, match=r"start\.csv: line 6: start_time_s changes"):
        load_rl_label_students_csv(write("start.csv", text.replace("0.12,1,0.0", "0.16,1,0.0")))


def test_ethucy_negative_frame_names_file_and_line(write):
    """A row at a negative frame used to start a phantom recording (an extra scene, fewer objects on average)."""
    lines = _ethucy_text(peds=2, frames=4).splitlines(keepends=True)
    lines[2] = "-510.0\t1.0\t0.3\t8.1\n"
    with pytest.raises(DataError, match=r"neg\.txt: line 3: negative frame number -510 "):
        load_ethucy_txt(write("neg.txt", "".join(lines)))
    with pytest.raises(DataError, match=r"gap\.txt: line 6: negative frame number -10 "):  # blank lines counted
        load_ethucy_txt(write("gap.txt", "".join(lines[:2] + ["\n", "\n"] + lines[3:4] + ["-10\t9\t0\t0\n"])))


def test_real_ethucy_file_with_one_negative_row_is_refused(ucy, tmp_path):
    """uni_examples.txt loads as before; with one extra row at frame -510 it is refused (it used to load, with a
    phantom recording that starts 510 frames early)."""
    original = (ucy / "ethucy_meters" / "uni_examples.txt").read_text()
    good = tmp_path / "uni_examples.txt"
    good.write_text(original)
    assert len(load_dataset(str(good)).scenes) > 0
    lines = original.splitlines(keepends=True)
    lines.insert(40, "-510.0\t1.0\t0.294651153476\t8.09056721029\n")
    bad = tmp_path / "uni_bad.txt"
    bad.write_text("".join(lines))
    with pytest.raises(DataError, match=r"uni_bad\.txt: line 41: negative frame number -510 "):
        load_dataset(str(bad))


def test_any_negative_frame_in_any_row_is_refused(tmp_path):
    """Property: whatever row (among blank lines too) holds whatever negative frame, the error names its line."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    rows = _ethucy_text(peds=3, frames=5).splitlines()

    @settings(max_examples=200, deadline=None)
    @given(row=st.integers(0, len(rows) - 1),
           frame=st.one_of(st.floats(-1e9, -1e-6), st.integers(-10**6, -1).map(float)),
           blanks=st.lists(st.booleans(), min_size=len(rows), max_size=len(rows)))
    def check(row, frame, blanks):
        edited = [f"{frame!r}\t{line.split(chr(9), 1)[1]}" if k == row else line for k, line in enumerate(rows)]
        out, line_of_row = [], None
        for k, (line, blank) in enumerate(zip(edited, blanks)):
            out += [""] if blank else []
            out.append(line)
            line_of_row = len(out) if k == row else line_of_row
        path = tmp_path / "p.txt"
        path.write_text("\n".join(out) + "\n")
        with pytest.raises(DataError, match=rf"p\.txt: line {line_of_row}: negative frame number"):
            load_ethucy_txt(path)

    check()
