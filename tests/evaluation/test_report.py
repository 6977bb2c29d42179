"""``rllabel report`` on a tiny evaluation: the page opens in real headless Chromium, every image loads, the tables
are there and the numbers in the page are the ones in metrics.json, string for string (3 decimals)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from rllabel.cli import main  # noqa: E402
from rllabel.data.registry import Dataset  # noqa: E402
from rllabel.data.stats import scene_stats  # noqa: E402
from rllabel.evaluation.harness import evaluate, parse_methods  # noqa: E402
from rllabel.evaluation.report import ReportOptions, build_report  # noqa: E402
from rllabel.geometry.metrics import METRICS  # noqa: E402
from tests.conftest import CHROMIUM, CHROMIUM_ARGS, line_scene, require_chromium  # noqa: E402

TINY = ReportOptions(strip_frames=2, gif_frames=3, seg_frames=2, seg_scenes=1, progress=False)


def _dataset() -> Dataset:
    # Two short scenes whose labels overlap on screen (spacing < panel width), so OCC is not zero.
    scenes = [line_scene(4, frames=51, spacing=0.7), line_scene(4, frames=51, spacing=1.0, seed=1)]
    return Dataset("tiny-court", "court", scenes, {"train": [], "val": [], "test": [0, 1]}, synthetic=True)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    ds = _dataset()
    evaluate(ds, "test", parse_methods("no,force-published,force"), str(root / "eval"), log=lambda s: None)
    shutil.rmtree(root / "eval" / "rollouts" / "force")  # a method without rollouts: a note, not a crash
    run = root / "run"
    run.mkdir()
    (run / "progress.csv").write_text(
        "step,iteration,train/reward,val/OCC,val/INT,val/DIST_m,val/objective\n"
        "100,1,-0.2,,,,\n200,2,-0.1,0.2,0.05,1.5,0.3\n300,3,-0.05,,,,\n400,4,-0.02,0.15,0.04,1.7,0.25\n")
    summary = build_report([root / "eval"], root / "out", runs=[run, root / "missing-run"], options=TINY,
                           datasets={ds.name: ds}, log=lambda s: None)
    return root, ds, summary


def test_report_files_and_notes(built):
    root, _, summary = built
    out = root / "out"
    for name in ("index.html", "report.md", "report.json"):
        assert (out / name).is_file(), name
    md = (out / "report.md").read_text()
    assert "Table 1" in md and "Table 2" in md and "| method |" in md
    notes = " ".join(summary["notes"]) + (out / "index.html").read_text()
    assert "missing-run" in notes  # a run folder without progress.csv
    assert "no rollouts" in notes  # the 'force' method whose rollouts were removed
    assert "no value heatmaps" in notes  # no rl method
    assert (out / "img" / "training.png").is_file()
    assert summary.get("render_ms_per_frame"), f"MuJoCo offscreen rendering failed (MUJOCO_GL=egl?): {notes[-2000:]}"
    rows = {r["method"]: r for r in summary["pixel_vs_ray"]}
    assert set(rows) == {"no", "force-published"}
    # Pixel and ray-cast measurements describe the same frames: same order of magnitude, both defined.
    for r in rows.values():
        assert r["label_frames"] > 0
        assert 0.0 <= r["pixel_hidden"] <= 1.0 and 0.0 <= r["ray_occluded_area"] <= 1.0


@pytest.mark.slow
def test_report_in_headless_chromium(built):
    require_chromium()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("playwright is missing: pip install -e '.[test]' (no 'playwright install' needed)")
    root, ds, _ = built
    metrics = json.loads((root / "eval" / "metrics.json").read_text())
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            page = browser.new_page()
            page.goto((root / "out" / "index.html").resolve().as_uri(), wait_until="load")
            images = page.eval_on_selector_all(
                "img", "els => els.map(e => [e.getAttribute('src'), e.complete, e.naturalWidth])")
            cells = page.eval_on_selector_all("[data-metric]", "els => els.map(e => [e.dataset.metric, e.textContent])")
            headings = page.eval_on_selector_all("h2", "els => els.map(e => e.textContent)")
            tables = page.eval_on_selector_all("table", "els => els.length")
        finally:
            browser.close()
    assert images, "the report shows no images"
    broken = [src for src, complete, width in images if not complete or width <= 0]
    assert not broken, f"broken images: {broken}"
    srcs = {src for src, _, _ in images}
    assert any(s.endswith(".gif") for s in srcs) and any(s.endswith(".jpg") for s in srcs)
    assert tables >= 4
    assert any(h.startswith("Table 1") for h in headings) and any(h.startswith("Table 2") for h in headings)
    shown: dict[str, list[str]] = {}
    for key, text in cells:
        shown.setdefault(key, []).append(text)
    name = metrics["dataset"]
    checked = 0
    for method, values in metrics["methods"].items():
        for k in METRICS:
            assert shown.get(f"{name}|{method}|{k}"), f"{method} {k} not in the page"
            assert set(shown[f"{name}|{method}|{k}"]) == {f"{values[k]:.3f}"}, (method, k)
            lo, hi = values[f"{k}_ci95"]
            assert shown[f"{name}|{method}|{k}_ci95"] == [f"[{lo:.3f}, {hi:.3f}]"], (method, k)
            checked += 1
    assert checked == len(metrics["methods"]) * len(METRICS)
    stats = scene_stats(ds.scenes)
    for k in ("avg_max_objects", "avg_speed", "avg_distance"):
        assert shown[f"{name}|table1|{k}"] == [f"{stats[k]:.3f}"]


def test_cli_report_without_renders_and_bad_input(built, tmp_path, capsys):
    root, _, _ = built
    # The CLI loads the data set by name; 'tiny-court' is not one, so Table 1 gives way to a note.
    assert main(["report", "--from", str(root / "eval"), "--out", str(tmp_path / "r"), "--no-render", "--no-progress"]) == 0
    out = capsys.readouterr()
    assert "index.html" in out.out and "cannot load the data set" in out.err
    assert (tmp_path / "r" / "index.html").is_file()
    assert main(["report", "--from", str(tmp_path / "nothing"), "--out", str(tmp_path / "r2")]) == 2
    err = capsys.readouterr().err
    assert "metrics.json" in err and "Traceback" not in err


def test_verdict_names_the_best_methods_and_who_beats_force():
    from rllabel.evaluation.report import verdict

    m = {"dataset": "nba", "split": "test", "methods": {
        "no": {"OCC": 0.26, "INT": 0.0, "DIST_m": 0.0}, "force": {"OCC": 0.08, "INT": 0.06, "DIST_m": 4.1},
        "authors": {"OCC": 0.07, "INT": 0.05, "DIST_m": 8.5}, "rl": {"OCC": 0.09, "INT": 0.04, "DIST_m": 3.0}}}
    text = verdict(m)
    assert "fewest occlusions authors" in text and "fewest crossings no" in text and "motion among the methods that move labels rl" in text
    assert "Better than the tuned force on both OCC and INT: authors (0.070 / 0.050" in text and "rl (" not in text.split("Better")[1]


def test_a_checkpoints_training_curve_is_its_model_cards_csv_or_its_runs_progress(tmp_path):
    """The report draws a shipped policy's curve from the CSV beside it, a run's best.pt from its run folder."""
    from rllabel.evaluation.report import _read_run, _training_log

    run = tmp_path / "run"
    run.mkdir()
    (run / "best.pt").write_bytes(b"")
    assert _training_log(run / "best.pt") is None  # no progress.csv: no curve
    (run / "progress.csv").write_text("step,iteration,train/reward\n100,1,-0.2\n")
    assert _training_log(run / "best.pt") == run
    (run / "best-progress.csv").write_text("step,iteration,train/reward\n100,1,-0.1\n")
    assert _training_log(run / "best.pt") == run / "best-progress.csv"  # a model card's curve wins
    assert _training_log(None) is None

    policies = Path(__file__).resolve().parents[2] / "policies"
    # The cards' chosen checkpoints: step and validation objective (both files were chosen on the validation
    # scenes and the unseen suite's validation part together, so a curve's lowest val/objective lies elsewhere).
    for name, step, val in (("nba", 1_500_000, 0.1196), ("stu", 1_356_153, 0.2375)):
        log = _training_log(policies / f"{name}.pt")
        assert log == policies / f"{name}-progress.csv", name
        curve = _read_run(log, notes := [])
        assert curve is not None and not notes, notes
        assert curve["name"] == f"{name}-progress"
        at = list(curve["step"]).index(step)
        assert round(float(curve["val"]["objective"][at]), 4) == val, name


def test_synthetic_banner_is_bold_html_not_escaped_markup(built):
    """The banner that warns a reader about synthetic scenes must render: a real <b> element, no literal tags."""
    from html.parser import HTMLParser

    class Notes(HTMLParser):
        def __init__(self):
            super().__init__(convert_charrefs=False)
            self.paras, self.bold, self._p, self._b = [], [], None, False

        def handle_starttag(self, tag, attrs):
            if tag == "p":
                self._p = []
            elif tag == "b" and self._p is not None:
                self._b = True
                self.bold.append("")

        def handle_endtag(self, tag):
            if tag == "p" and self._p is not None:
                self.paras.append("".join(self._p))
                self._p = None
            elif tag == "b":
                self._b = False

        def handle_data(self, data):
            if self._p is not None:
                self._p.append(data)
            if self._b:
                self.bold[-1] += data

        def handle_entityref(self, name):
            self.handle_data(f"&{name};")

    root, _, _ = built
    parser = Notes()
    parser.feed((root / "out" / "index.html").read_text())
    banner = [p for p in parser.paras if "built-in scenes" in p]
    assert len(banner) == 1, parser.paras[:5]
    assert "&lt;b&gt;" not in banner[0] and "<b>" not in banner[0], banner[0]
    assert "Synthetic scenes" in parser.bold
    assert "**Synthetic scenes**" in (root / "out" / "report.md").read_text()
