"""Property-based: whatever bytes a trajectory file holds, loading it gives scenes or a DataError, nothing else."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rllabel.data.registry import load_path
from rllabel.data.trajectories import Trajectories
from rllabel.errors import DataError

NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32).map(repr),
                   st.integers(-10**6, 10**6).map(str), st.sampled_from(["", "x", "1e400", "-0", "nan", " 3 ", "1,2"]))
ROW = st.lists(NUMBER, min_size=0, max_size=6).map(",".join)


def _load(name: str, text: str):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / name
        p.write_text(text)
        try:
            kind, scenes = load_path(p)
        except DataError:
            return None
        assert kind in ("court", "campus") and scenes
        for sc in scenes:
            assert isinstance(sc, Trajectories) and np.isfinite(sc.positions[sc.present]).all()
        return scenes


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=st.lists(ROW, max_size=40), name=st.sampled_from(["s.csv", "nba.csv", "x.txt", "a.vsp"]))
def test_random_rows_load_or_raise_data_error(rows, name):
    _load(name, "\n".join(rows))


def _scene_text(players: int, frames: int) -> list[str]:
    return [f"0,{p},{0.5 * p + 0.02 * f},{1.0 + 0.01 * f}" for p in range(players) for f in range(frames)]


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(["delete", "flip", "swap", "junk", "huge"])),
                      min_size=1, max_size=4),
       cut=st.integers(0, 10**6))
def test_mutated_scene_files_load_or_raise_data_error(edits, cut):
    """Deleted lines, flipped characters, swapped columns, junk and huge values in a valid one-scene file."""
    lines = _scene_text(3, 376)
    for pos, kind in edits:
        i = pos % len(lines)
        if kind == "delete":
            del lines[i]
        elif kind == "flip":
            s = lines[i]
            j = pos % max(len(s), 1)
            lines[i] = s[:j] + chr((ord(s[j]) + 1) % 128 if s else 48) + s[j + 1:]
        elif kind == "swap":
            a = lines[i].split(",")
            if len(a) == 4:
                a[2], a[3] = a[3], a[2]
                lines[i] = ",".join(a)
        elif kind == "junk":
            lines[i] = "not,a,number,here"
        else:
            a = lines[i].split(",")
            a[-1] = "4.5e16"
            lines[i] = ",".join(a)
        if not lines:
            break
    text = "\n".join(lines)
    _load("scene.csv", text[: len(text) - cut % max(len(text), 1)] if cut % 3 == 0 else text)
