"""Values no real recording has are refused with the file and object named; formats are found from content."""

from __future__ import annotations

import numpy as np
import pytest

from rllabel.data.registry import detect_format, load_path
from rllabel.data.trajectories import MAX_EXTENT_M, Trajectories
from rllabel.errors import DataError


def _scene_rows(players=3, frames=376, scene=0, jump_at=None):
    rows = []
    for p in range(players):
        for f in range(frames):
            x, y = 0.5 * p + 0.02 * f, 1.0
            if jump_at is not None and p == 1 and f == jump_at:
                x += 5.0  # a 5 m teleport in 0.04 s
            rows.append(f"{scene},{p},{x},{y}")
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize("value", [1e30, 1e300, -2 * MAX_EXTENT_M])
def test_far_away_positions_are_refused(value):
    pos = np.zeros((5, 2, 2))
    pos[3, 1, 0] = value
    with pytest.raises(DataError, match=r"implausible position .* frame 3, object b"):
        Trajectories(pos, np.ones((5, 2), bool), 0.04, ("a", "b"), source="f.csv")


def test_a_teleport_inside_a_scene_names_file_and_object(write):
    path = write("scenes.csv", _scene_rows(jump_at=100))
    # player 1's rows start on line 377, so its frame 100 is line 477
    with pytest.raises(DataError, match=r"implausible jump .*scenes.csv#scene0, line 477 between frames 99 and 100, object player_1"):
        load_path(path)


def test_a_one_scene_nba_file_is_court_data_whatever_its_name(write):
    path = write("my_recording.csv", _scene_rows())
    assert detect_format(path) == "nba_scenes_csv"
    kind, scenes = load_path(path)
    assert kind == "court" and len(scenes) == 1


def test_a_students_file_is_recognised_from_its_content(write):
    rows = [f"0.0,{p},{0.01 * f},{p * 0.5}" for p, n in ((0, 400), (1, 390)) for f in range(n)]
    path = write("nba_named_but_students.csv", "\n".join(rows) + "\n")
    assert detect_format(path) == "rl_label_students"


def test_a_swapped_column_off_the_court_is_refused(write):
    rows = _scene_rows().splitlines()
    s, p, x, y = rows[500].split(",")
    rows[500] = ",".join([s, p, "2.0", "13.0"])  # y beyond the 7.5 m half-width (and its margin)
    path = write("scenes.csv", "\n".join(rows) + "\n")
    with pytest.raises(DataError, match="off the court in .*scenes.csv#scene0, line 501 at frame 124"):
        load_path(path)
