"""The seed mean pairs each scene's mean over seeds with the rivals, and refuses folders that do not match."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rllabel.errors import RLLabelError
from rllabel.evaluation.seeds import Seed, format_seed_mean, seed_mean
from rllabel.geometry.metrics import t_interval

FORCE = {0: (0.10, 0.05, 4.0), 1: (0.20, 0.06, 5.0), 2: (0.15, 0.04, 3.0)}


def write_eval(folder: Path, seed_name: str, seed_scores: dict, force=FORCE, dataset="nba") -> Path:
    folder.mkdir(parents=True)
    rows = [(m, s, *v) for m, scores in (("force", force), (seed_name, seed_scores)) for s, v in scores.items()]
    with open(folder / "per_scene.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "scene", "OCC", "INT", "DIST_m"])
        w.writerows(rows)
    head = lambda sc: {k: float(np.mean([v[i] for v in sc.values()])) for i, k in enumerate(("OCC", "INT", "DIST_m"))}  # noqa: E731
    (folder / "metrics.json").write_text(json.dumps(
        {"dataset": dataset, "methods": {"force": head(force), seed_name: head(seed_scores)}}))
    return folder


def test_mean_over_seeds_is_paired_scene_by_scene(tmp_path):
    a = {0: (0.08, 0.04, 5.0), 1: (0.18, 0.07, 6.0), 2: (0.10, 0.03, 4.0)}
    b = {0: (0.06, 0.06, 6.0), 1: (0.22, 0.05, 6.0), 2: (0.12, 0.03, 5.0)}
    seeds = [Seed(write_eval(tmp_path / "s0", "mix", a), "mix"), Seed.parse(f"{write_eval(tmp_path / 's1', 'mix1', b)}:mix1")]
    result = seed_mean(seeds)[""]
    d = [(a[s][0] + b[s][0]) / 2 - FORCE[s][0] for s in range(3)]
    assert result["paired"]["force"]["OCC"]["mean"] == pytest.approx(np.mean(d))
    assert result["paired"]["force"]["OCC"]["ci95"] == pytest.approx(t_interval(d))
    assert result["mean"]["INT"] == pytest.approx((np.mean([0.04, 0.07, 0.03]) + np.mean([0.06, 0.05, 0.03])) / 2)
    assert "authors" not in result["paired"]
    text = format_seed_mean({"": result}, seeds)
    assert "not scored" in text and "mean below force on OCC and INT on 1 of 1 entries" in text
    # One seed is that method's own paired comparison with the rivals.
    one = seed_mean(seeds[:1])[""]
    assert one["mean"]["OCC"] == pytest.approx(np.mean([v[0] for v in a.values()]))
    assert one["paired"]["force"]["INT"]["ci95"] == pytest.approx(t_interval([a[s][1] - FORCE[s][1] for s in range(3)]))


def test_folders_that_disagree_are_refused(tmp_path):
    s0 = write_eval(tmp_path / "s0", "mix", FORCE)
    other = {k: (v[0] + 0.01, v[1], v[2]) for k, v in FORCE.items()}
    s1 = write_eval(tmp_path / "s1", "mix", FORCE, force=other)
    with pytest.raises(RLLabelError, match="force scores differently"):
        seed_mean([Seed(s0, "mix"), Seed(s1, "mix")])
    s2 = write_eval(tmp_path / "s2", "mix", FORCE, dataset="stu")
    with pytest.raises(RLLabelError, match="different data sets"):
        seed_mean([Seed(s0, "mix"), Seed(s2, "mix")])
    with pytest.raises(RLLabelError, match="no method 'vp'"):
        seed_mean([Seed(s0, "vp"), Seed(s0, "mix")])
    with pytest.raises(RLLabelError, match="no seeds given"):
        seed_mean([])
    with pytest.raises(RLLabelError, match="FOLDER:METHOD"):
        Seed.parse("just-a-folder")


def test_suite_folders_pair_entry_by_entry_and_the_script_exits_cleanly(tmp_path):
    for seed in ("s0", "s1"):
        for entry in ("nba-yaw-30", "nba-far3"):
            write_eval(tmp_path / seed / entry, "mix", FORCE)
    write_eval(tmp_path / "s1" / "nba-near2", "mix", FORCE)
    seeds = [Seed(tmp_path / "s0", "mix"), Seed(tmp_path / "s1", "mix")]
    assert sorted(seed_mean(seeds)) == ["nba-far3", "nba-yaw-30"]
    with pytest.raises(RLLabelError, match="nba-near2 are not in every"):
        seed_mean(seeds, ["nba-near2"])
    script = Path(__file__).resolve().parents[2] / "eval" / "seed_mean.py"
    out = tmp_path / "table.md"
    ok = subprocess.run([sys.executable, str(script), f"{tmp_path}/s0:mix", f"{tmp_path}/s1:mix", "--out", str(out)],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert "| nba-far3 | 3 |" in out.read_text()
    bad = subprocess.run([sys.executable, str(script), f"{tmp_path}/s0:mix", f"{tmp_path}/nowhere:mix"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "no per_scene.csv" in bad.stderr and "Traceback" not in bad.stderr


def test_seeds_scored_on_other_scenes_are_refused(tmp_path):
    s0 = write_eval(tmp_path / "s0", "mix", FORCE)
    fewer = {k: v for k, v in FORCE.items() if k != 2}
    s1 = write_eval(tmp_path / "s1", "mix", fewer, force=FORCE)
    with pytest.raises(RLLabelError, match="different scenes"):
        seed_mean([Seed(s0, "mix"), Seed(s1, "mix")])
