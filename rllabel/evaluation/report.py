"""``rllabel report``: evaluation folders (and training logs) -> one self-contained HTML page and a Markdown copy.

Input: one ``rllabel eval --out DIR`` folder per data set (``metrics.json``, ``per_scene.csv``, ``rollouts/``)
and optionally training run folders holding ``progress.csv``. Output, all in ``REPORT_DIR``:
``index.html``, ``report.md``, ``report.json`` (the numbers measured while building the report) and ``img/``
(every picture, referenced by relative paths, so the folder can be moved or zipped as it is).

Sections: Table 1 (scene statistics beside the paper's), Table 2 (OCC, INT, DIST per method and data set beside the
paper's), every harness metric with its 95 % interval, per-scene distributions, training curves (Figure 9), value
heatmaps (Figure 10), frames and clips of what each method does, and pixel-accurate occlusion from MuJoCo
segmentation renders against the ray-cast numbers on the same frames. A missing input (no training logs, a method
without rollouts, a checkpoint without a critic, no OpenGL) drops its section with a note; it never stops the report.

Numbers from ``metrics.json`` are printed with :func:`fmt` (3 decimals, always), and every such cell carries
``data-metric="<data set>|<method>|<key>"`` so that a test can compare the page with the file string for string.
"""

from __future__ import annotations

import csv
import html
import json
import math
import os
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from rllabel.errors import RLLabelError
from rllabel.profiles import NBA, STU, profile

METRIC_LABELS = {
    "OCC": "OCC", "OCC_labels": "OCC labels", "OCC_objects": "OCC objects", "OCC_own": "OCC own", "OCC_union": "OCC union (authors' log)",
    "INT": "INT", "DIST_m": "DIST (m)", "DIST_pct": "DIST (%)", "occluded_area": "occluded area",
    "jitter": "jitter (px/s²)", "leader_length": "leader (px)", "offscreen": "off-screen", "readable": "readable",
}
PAPER_NAMES = {"no": "No management", "force": "Force (plane Hedgehog)", "rl": "RL-Label"}
"""Rows of the paper's Table 2 (keys of harness.PAPER_TABLE2)."""
PAPER_RATIOS = {"nba": (0.8, 0.5, 0.65), "stu": (0.86, 0.33, 0.23)}
"""The paper's RL / Force ratios on OCC, INT, DIST."""


@dataclass
class ReportOptions:
    """How much to render; the defaults build both data sets' report in a few minutes on two CPU cores."""

    render: bool = True
    """Render frames, clips and segmentation (False: tables and plots only)."""
    render_scene: int = 0
    """Which of the evaluated scenes (position in metrics.json's ``scenes``) gets the frame strip and clip."""
    strip_frames: int = 6
    """Frames in each method's strip."""
    strip_size: tuple[int, int] = (960, 540)
    gif_frames: int = 40
    gif_stride: int = 5
    """Physics steps between clip frames: 5 = one decision (0.1 s), so the 10 fps clip plays in real time."""
    gif_size: tuple[int, int] = (640, 360)
    seg_frames: int = 24
    """Frames per scene and method measured with segmentation renders (pixel-accurate occlusion)."""
    seg_scenes: int | None = None
    """How many of the evaluated scenes get segmentation measurements (None: all)."""
    seg_size: tuple[int, int] = (960, 540)
    seg_min_pixels: int = 3
    """A target counts as hidden by a label when at least this many of its pixels are."""
    heatmap_labels: int = 3
    heatmap_grid: int = 15
    heatmap_step: int = 30
    progress: bool = True


def fmt(value) -> str:
    """The one number format of the report: 3 decimals (``n/a`` for missing or non-finite values)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return "n/a"
    return f"{v:.3f}" if math.isfinite(v) else "n/a"


def _numeric(text: str) -> bool:
    try:
        float(text.replace(",", ""))
        return True
    except ValueError:
        return text in ("n/a", "–")


def fmt_ci(ci) -> str:
    if not isinstance(ci, (list, tuple)) or len(ci) != 2:
        return "n/a"
    return f"[{fmt(ci[0])}, {fmt(ci[1])}]"


# --------------------------------------------------------------------------------------------- inputs


@dataclass
class EvalInput:
    key: str
    """Unique section key (the data set's name, suffixed if two folders evaluate the same data set)."""
    folder: Path
    metrics: dict
    per_scene: list[dict]
    dataset: object | None
    notes: list


def _read_eval(folder: Path, datasets: dict, notes: list) -> EvalInput:
    mpath = folder / "metrics.json"
    if not mpath.is_file():
        raise RLLabelError(f"{folder} holds no metrics.json (make it with 'rllabel eval --out {folder}')")
    try:
        metrics = json.loads(mpath.read_text())
    except json.JSONDecodeError as err:
        raise RLLabelError(f"{mpath} is not valid JSON ({err})") from None
    if "methods" not in metrics or "dataset" not in metrics:
        raise RLLabelError(f"{mpath} lacks 'dataset' or 'methods' (not written by rllabel eval?)")
    rows = []
    cpath = folder / "per_scene.csv"
    if cpath.is_file():
        with open(cpath, newline="") as f:
            rows = list(csv.DictReader(f))
    else:
        notes.append(f"{folder}: no per_scene.csv, so no per-scene distributions.")
    name = str(metrics["dataset"])
    ds = datasets.get(name)
    if ds is None:
        ds = _load_dataset(name, metrics, notes)
    return EvalInput(name, folder, metrics, rows, ds, [])


def _load_dataset(name: str, metrics: dict, notes: list):
    """The data set named in metrics.json (for Table 1 and team colours), or None with a note."""
    from rllabel.data import load_dataset

    tried = [name]
    src = str(metrics.get("meta", {}).get("data", "")).split("#")[0]
    if src and src != name and Path(src).exists() and name not in ("nba", "stu"):
        tried.append(src)
    for spec in tried:
        try:
            ds = load_dataset(spec)
        except Exception as err:  # noqa: BLE001 - any failure only drops Table 1 for this data set
            last = f"{type(err).__name__}: {err}"
            continue
        if ds.name == name or spec != name:
            return ds
        last = f"'{name}' is not available here ({ds.notice or 'a different data set came back'})"
    notes.append(f"{name}: cannot load the data set ({last}); no Table 1 row and no team colours.")
    return None


def _layout(ev: EvalInput):
    from rllabel.scene.layout import Layout

    raw = ev.metrics.get("meta", {}).get("config", {}).get("layout")
    if isinstance(raw, dict):
        known = {f.name for f in fields(Layout)}
        return Layout(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items() if k in known})
    if ev.dataset is not None:
        from rllabel.envs import config_for

        return config_for(ev.dataset).layout
    return Layout()


def _kind(ev: EvalInput) -> str:
    if ev.dataset is not None:
        return ev.dataset.kind
    guess = STU if ("stu" in ev.key or "campus" in ev.key) else NBA  # an evaluation folder without its data set
    return profile(str(ev.metrics.get("dataset", "")), default=guess).kind


def _ray_grid(ev: EvalInput):
    from rllabel.geometry.occlusion import DEFAULT_GRID

    return tuple(ev.metrics.get("meta", {}).get("config", {}).get("ray_grid") or DEFAULT_GRID)


def _read_run(folder: Path, notes: list) -> dict | None:
    path = folder / "progress.csv" if folder.is_dir() else folder
    if not path.is_file():
        notes.append(f"{folder}: no progress.csv, so no training curve for it.")
        return None
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))

    def col(name):
        out = []
        for r in rows:
            try:
                out.append(float(r.get(name) or "nan"))
            except ValueError:
                out.append(float("nan"))
        return np.array(out)

    if not rows or "train/reward" not in rows[0]:
        notes.append(f"{path}: no 'train/reward' column, so no training curve for it.")
        return None
    name = path.parent.name if path.name == "progress.csv" else path.stem
    return {"name": name, "path": str(path), "step": col("step"), "iteration": col("iteration"),
            "reward": col("train/reward"), "deterministic_reward": col("train_scenes/reward"),
            "val": {k: col(f"val/{k}") for k in ("OCC", "INT", "DIST_m", "objective")}}


# --------------------------------------------------------------------------------------------- figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_per_scene(ev: EvalInput, path: Path) -> bool:
    """Box plots of every metric's per-scene values, one box per method, the scenes drawn as points."""
    from rllabel.geometry.metrics import METRICS

    methods = list(dict.fromkeys(r["method"] for r in ev.per_scene))
    if not methods:
        return False
    plt = _plt()
    fig, axes = plt.subplots(3, 4, figsize=(12, 7.2), dpi=80)
    rng = np.random.default_rng(0)
    for ax, key in zip(axes.ravel(), METRICS):
        data = [[float(r[key]) for r in ev.per_scene if r["method"] == m and r.get(key) not in (None, "")]
                for m in methods]
        ax.boxplot(data, widths=0.5, showfliers=False)
        for k, vals in enumerate(data):
            ax.scatter(k + 1 + rng.uniform(-0.12, 0.12, len(vals)), vals, s=12, alpha=0.7, zorder=3)
        ax.set_title(METRIC_LABELS.get(key, key), fontsize=10)
        # Slanted, right-aligned names so that five or more methods do not overlap under their boxes.
        ax.set_xticks(range(1, len(methods) + 1), methods, rotation=35, ha="right", rotation_mode="anchor", fontsize=8)
        ax.tick_params(axis="y", labelsize=8)
    fig.suptitle(f"{ev.key}: per-scene values ({len(ev.metrics.get('scenes', []))} scenes)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def plot_training(runs: list[dict], path: Path) -> None:
    """Figure 9: mean reward per agent decision over training, and the validation metrics where logged."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), dpi=80)
    for run in runs:
        axes[0].plot(run["step"], run["reward"], label=run["name"], lw=1.2)
        det = run.get("deterministic_reward")
        if det is not None and np.isfinite(det).any():  # the deterministic policy, every label controlled
            ok = np.isfinite(det)
            axes[0].plot(run["step"][ok], det[ok], marker="o", ms=3, lw=1, ls="--",
                         label=f"{run['name']} deterministic (train scenes)")
        for ax, keys in ((axes[1], ("OCC", "INT")), (axes[2], ("DIST_m",))):
            for k in keys:
                v = run["val"][k]
                ok = np.isfinite(v)
                if ok.any():
                    ax.plot(run["step"][ok], v[ok], marker="o", ms=3, lw=1, label=f"{run['name']} {k}")
    axes[0].set_title("train/reward (per label decision)", fontsize=10)
    axes[1].set_title("validation OCC, INT", fontsize=10)
    axes[2].set_title("validation DIST (m)", fontsize=10)
    for ax in axes:
        ax.set_xlabel("agent decisions")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_pixel_vs_ray(rows: list[dict], path: Path) -> None:
    """Scatter of per-label-frame pixel-measured against ray-cast numbers, one panel per comparison."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), dpi=80)
    for r in rows:
        lab = f"{r['dataset']} {r['method']}"
        axes[0].scatter(r["_ray_area"], r["_pix_hidden"], s=5, alpha=0.4, label=lab)
        jitter = np.random.default_rng(0).uniform(-0.12, 0.12, (2, len(r["_ray_occ"])))
        axes[1].scatter(r["_ray_occ"] + jitter[0], r["_pix_occ"] + jitter[1], s=5, alpha=0.4, label=lab)
    axes[0].plot([0, 1], [0, 1], "k--", lw=0.8)
    axes[0].set_xlabel("ray-cast occluded_area (8 x 8 lines of sight)")
    axes[0].set_ylabel("pixel: fraction of panel hidden")
    lim = max([3.0] + [float(np.nanmax(np.r_[r["_ray_occ"], r["_pix_occ"], 0])) for r in rows]) + 0.5
    axes[1].plot([0, lim], [0, lim], "k--", lw=0.8)
    axes[1].set_xlabel("ray-cast OCC (3 x 3 rays)")
    axes[1].set_ylabel("pixel: targets hidden by the label")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=6, markerscale=2, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# --------------------------------------------------------------------------------------------- report model


class Page:
    """Builds the HTML body and the Markdown copy side by side."""

    def __init__(self):
        self.html: list[str] = []
        self.md: list[str] = []

    def h(self, level: int, text: str, anchor: str = "") -> None:
        a = f' id="{anchor}"' if anchor else ""
        self.html.append(f"<h{level}{a}>{html.escape(text)}</h{level}>")
        self.md += ["", "#" * level + " " + text, ""]

    def p(self, text: str, cls: str = "", lead: str = "") -> None:
        """A paragraph of plain text; ``lead`` is a bold opening (``<b>`` / ``**``), the only markup a paragraph
        takes, so the text itself is always escaped."""
        c = f' class="{cls}"' if cls else ""
        bold = f"<b>{html.escape(lead)}</b> " if lead else ""
        self.html.append(f"<p{c}>{bold}{html.escape(text)}</p>")
        self.md += [("> " if cls == "note" else "") + (f"**{lead}** " if lead else "") + text, ""]

    def note(self, text: str) -> None:
        self.p(text, "note")

    def table(self, head: list[str], rows: list[list], caption: str = "") -> None:
        """Rows of cells; a cell is text or ``(text, data_metric_key)``."""
        out = ["<table>"]
        if caption:
            out.append(f"<caption>{html.escape(caption)}</caption>")
        out.append("<thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr></thead><tbody>")
        for row in rows:
            cells = []
            for c in row:
                if isinstance(c, tuple):
                    text, key = c
                    cells.append(f'<td data-metric="{html.escape(key)}">{html.escape(text)}</td>')
                else:
                    cls = "" if _numeric(str(c)) else ' class="l"'
                    cells.append(f"<td{cls}>{html.escape(str(c))}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</tbody></table>")
        self.html.append("\n".join(out))
        if caption:
            self.md += [f"*{caption}*", ""]
        self.md.append("| " + " | ".join(head) + " |")
        self.md.append("|" + "---|" * len(head))
        for row in rows:
            self.md.append("| " + " | ".join((c[0] if isinstance(c, tuple) else str(c)) for c in row) + " |")
        self.md.append("")

    def img(self, src: str, alt: str, width: str = "") -> None:
        w = f' style="width:{width}"' if width else ""
        self.html.append(f'<figure><img src="{html.escape(src)}" alt="{html.escape(alt)}"{w}>'
                         f"<figcaption>{html.escape(alt)}</figcaption></figure>")
        self.md += [f"![{alt}]({src})", ""]

    def row(self, items: list[tuple[str, str]], width: str = "420px") -> None:
        """Figures side by side (wrapping): ``(src, caption)`` pairs."""
        figs = "".join(f'<figure><img src="{html.escape(s)}" alt="{html.escape(c)}" style="width:{width}">'
                       f"<figcaption>{html.escape(c)}</figcaption></figure>" for s, c in items)
        self.html.append(f'<div class="row">{figs}</div>')
        self.md += [" ".join(f"![{c}]({s})" for s, c in items), ""]

    def strip(self, srcs: list[str], captions: list[str], alt: str) -> None:
        items = "".join(f'<figure class="frame"><a href="{html.escape(s)}"><img src="{html.escape(s)}" '
                        f'alt="{html.escape(alt)} {html.escape(c)}"></a><figcaption>{html.escape(c)}</figcaption></figure>'
                        for s, c in zip(srcs, captions))
        self.html.append(f'<div class="strip">{items}</div>')
        self.md += [" ".join(f"![{alt} {c}]({s})" for s, c in zip(srcs, captions)), ""]


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1280px;
padding:0 1em;color:#222;line-height:1.4}
h1{margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.8em 0;font-size:.9em}caption{text-align:left;font-weight:600;padding:.3em 0}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}th{background:#f3f3f3}
td:first-child,th:first-child,td.l{text-align:left}.row{display:flex;flex-wrap:wrap;gap:12px}
.note{background:#fff6db;border-left:4px solid #e0b000;padding:.4em .8em}
.strip{display:flex;gap:6px;overflow-x:auto}.strip figure{margin:0}.strip img{width:300px;height:auto;display:block}
figure{margin:.6em 0}figure img{max-width:100%}figcaption{font-size:.8em;color:#555}
.meta{color:#666;font-size:.85em}
"""


# --------------------------------------------------------------------------------------------- build


def build_report(from_dirs, out_dir, runs=(), options: ReportOptions | None = None, datasets: dict | None = None,
                 log=print) -> dict:
    """Write ``index.html``, ``report.md``, ``report.json`` and ``img/`` to ``out_dir``; returns the summary.

    Args:
        from_dirs: evaluation folders (``rllabel eval --out``), one per data set.
        out_dir: the report folder (created).
        runs: training run folders (or progress.csv files); runs beside an rl method's checkpoint are added.
        options: what to render and how much.
        datasets: already loaded data sets by name (otherwise the one named in metrics.json is loaded).
        log: where progress messages go.
    """
    opt = options or ReportOptions()
    t_start = time.perf_counter()
    out = Path(out_dir)
    img = out / "img"
    img.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    if not from_dirs:
        raise RLLabelError("no evaluation folder given (--from DIR [DIR ...])")
    evals: list[EvalInput] = []
    suites = [Path(d) for d in from_dirs if (Path(d) / "suite.json").is_file()]  # rllabel eval --suite folders
    for d in from_dirs:
        if Path(d) in suites:
            continue
        ev = _read_eval(Path(d), datasets or {}, notes)
        base, k = ev.key, 2
        while any(e.key == ev.key for e in evals):
            ev.key, k = f"{base}#{k}", k + 1
        evals.append(ev)

    run_dirs = [Path(r) for r in runs]
    for ev in evals:  # training logs beside the checkpoints of rl methods
        for m in ev.metrics["methods"].values():
            run = _training_log(_checkpoint_path(m.get("checkpoint"), ev.folder))
            if run is not None and run not in run_dirs:
                run_dirs.append(run)
    summary = {"out": str(out), "datasets": [e.key for e in evals], "timings": {}, "pixel_vs_ray": [], "notes": notes}

    page = Page()
    created = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    page.html.append('<h1>rllabel evaluation report</h1>')
    page.md += ["# rllabel evaluation report", ""]
    page.p(f"Built {created} from " + ", ".join(f"{e.key} ({e.folder}, {e.metrics.get('split', '?')} scenes "
                                                 f"{e.metrics.get('scenes', [])})" for e in evals) + ".", "meta")
    synthetic = [e.key for e in evals if e.metrics.get("meta", {}).get("synthetic")]
    if synthetic:
        page.p(f"({', '.join(synthetic)}): rllabel's built-in scenes, used because the public "
               "data was not found ('rllabel data download' fetches it). These numbers are not comparable with the "
               "paper's.", "note", lead="Synthetic scenes")
    notes_at = len(page.html), len(page.md)
    _section_suites(page, suites)

    t = time.perf_counter()
    _section_verdict(page, evals)
    _section_table1(page, evals)
    _section_table2(page, evals)
    _section_metrics(page, evals)
    _section_distributions(page, evals, img, notes)
    summary["timings"]["tables_s"] = time.perf_counter() - t

    t = time.perf_counter()
    run_data = [r for r in (_read_run(d, notes) for d in run_dirs) if r is not None]
    _section_training(page, run_data, img, summary)
    summary["timings"]["training_s"] = time.perf_counter() - t

    t = time.perf_counter()
    _section_heatmaps(page, evals, img, opt, summary, log)
    summary["timings"]["heatmaps_s"] = time.perf_counter() - t

    t = time.perf_counter()
    _section_renders(page, evals, img, opt, summary, log)
    summary["timings"]["renders_s"] = time.perf_counter() - t
    summary["timings"]["total_s"] = time.perf_counter() - t_start

    page.h(2, "Build", "build")
    tm = summary["timings"]
    page.p(f"Report built in {tm['total_s']:.1f} s (tables and plots {tm['tables_s']:.1f} s, training curves "
           f"{tm['training_s']:.1f} s, heatmaps {tm['heatmaps_s']:.1f} s, renders {tm['renders_s']:.1f} s). "
           + (f"Render time per frame: " + "; ".join(f"{k} {v:.0f} ms" for k, v in summary.get("render_ms_per_frame", {}).items())
              + " (a segmentation frame is two renders plus one per label whose panel overlaps a target on "
              "screen, with the pixel counting)." if summary.get("render_ms_per_frame") else ""))

    # Notes gathered while building go to the top, where a reader sees what is missing.
    n_html = ['<h2 id="notes">Notes</h2>'] + [f'<p class="note">{html.escape(n)}</p>' for n in notes] if notes else []
    n_md = (["", "## Notes", ""] + [f"> {n}\n" for n in notes]) if notes else []
    page.html[notes_at[0]:notes_at[0]] = n_html
    page.md[notes_at[1]:notes_at[1]] = n_md

    doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
           "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
           f"<title>rllabel report: {html.escape(', '.join(e.key for e in evals))}</title><style>{CSS}</style></head>"
           "<body>\n" + "\n".join(page.html) + "\n</body></html>\n")
    (out / "index.html").write_text(doc)
    (out / "report.md").write_text("\n".join(page.md).strip() + "\n")
    clean = {k: v for k, v in summary.items()}
    clean["pixel_vs_ray"] = [{k: v for k, v in r.items() if not k.startswith("_")} for r in summary["pixel_vs_ray"]]
    (out / "report.json").write_text(json.dumps(clean, indent=1, default=float))
    summary["html"] = str(out / "index.html")
    summary["markdown"] = str(out / "report.md")
    return summary


def _training_log(ck: Path | None) -> Path | None:
    """The training curve of a checkpoint, so that a report shows how the evaluated policy was trained.

    A shipped policy (``policies/nba.pt``) has its model card's curve beside it (``policies/nba-progress.csv``);
    a run's ``best.pt`` has the run's ``progress.csv`` in its folder. None when neither exists.
    """
    if ck is None:
        return None
    card = ck.with_name(f"{ck.stem}-progress.csv")
    if card.is_file():
        return card
    return ck.parent if (ck.parent / "progress.csv").is_file() else None


def _checkpoint_path(ckpt, folder: Path) -> Path | None:
    if not ckpt:
        return None
    p = Path(ckpt)
    for cand in (p, folder / p):
        if cand.is_file():
            return cand.resolve()
    return None


def _rl_methods(ev: EvalInput):
    return [(n, m) for n, m in ev.metrics["methods"].items() if m.get("checkpoint")]


def _paper_key(name: str, m: dict) -> str | None:
    if name == "no":
        return "no"
    if name == "force-published":
        return "force"
    if m.get("checkpoint") and name == "rl":
        return "rl"
    return None


def _section_suites(page: Page, folders: list[Path]) -> None:
    """The table of each ``rllabel eval --suite`` folder (its suite.json; the same rows as its suite.md)."""
    from rllabel.evaluation.suite import suite_rows, win_tally

    for folder in folders:
        try:
            summary = json.loads((folder / "suite.json").read_text())
            head, rows = suite_rows(summary)
        except (ValueError, KeyError, TypeError) as err:
            raise RLLabelError(f"{folder}/suite.json is not a suite summary ({type(err).__name__}: {err})") from None
        page.h(2, f"Suite {summary['suite']} ({summary['part']} part, {folder})", f"suite-{summary['suite']}")
        page.p("Placers on scenes no training or selection has seen (rllabel eval --suite). Differences to force "
               "and authors: mean over scenes and paired 95 % Student-t interval of the per-scene difference "
               "(negative: fewer than the rival), on the entries in the win condition.")
        page.table(head, rows)
        for line in win_tally(summary):
            page.p(line.lstrip("- "))


def _section_table1(page: Page, evals: list[EvalInput]) -> None:
    from rllabel.data.stats import PAPER_TABLE1, scene_stats

    page.h(2, "Table 1: scene statistics", "table1")
    rows = []
    for ev in evals:
        paper = PAPER_TABLE1.get(ev.key.split("#")[0].lower())
        if ev.dataset is not None:
            s = scene_stats(ev.dataset.scenes)
            test = scene_stats([ev.dataset.scenes[i] for i in ev.metrics.get("scenes", [])
                                if 0 <= i < len(ev.dataset.scenes)])
            rows.append([f"{ev.key} (rllabel, all scenes)", (str(s["scenes"]), f"{ev.key}|table1|scenes"),
                         (fmt(s["avg_max_objects"]), f"{ev.key}|table1|avg_max_objects"),
                         (fmt(s["avg_speed"]), f"{ev.key}|table1|avg_speed"),
                         (fmt(s["avg_distance"]), f"{ev.key}|table1|avg_distance")])
            rows.append([f"{ev.key} (rllabel, evaluated scenes)", str(test["scenes"]), fmt(test["avg_max_objects"]),
                         fmt(test["avg_speed"]), fmt(test["avg_distance"])])
        if paper:
            rows.append([f"{ev.key} (paper)", str(paper["scenes"]), f"{paper['avg_max_objects']}",
                         f"{paper['avg_speed']:.2f}", f"{paper['avg_distance']:.2f}"])
    if rows:
        page.table(["data set", "scenes", "avg max #objects", "avg speed (m/s)", "avg moving distance per scene (m)"], rows)
    else:
        page.note("No data set could be loaded, so Table 1 is left out.")


def verdict(metrics: dict) -> str:
    """One sentence per data set: the lowest OCC, INT and DIST, and which methods beat the tuned force on both
    OCC and INT (the comparison that matters for a learned or planned placement)."""
    ms = metrics["methods"]
    best = {k: min(ms, key=lambda n: ms[n][k]) for k in ("OCC", "INT")}
    moving = {n: v for n, v in ms.items() if n != "no"} or ms
    best["DIST_m"] = min(moving, key=lambda n: moving[n]["DIST_m"])
    text = (f"{metrics['dataset']} ({metrics['split']} scenes): fewest occlusions {best['OCC']} "
            f"(OCC {ms[best['OCC']]['OCC']:.3f}), fewest crossings {best['INT']} (INT {ms[best['INT']]['INT']:.3f}), "
            f"least extra motion among the methods that move labels {best['DIST_m']} "
            f"(DIST {ms[best['DIST_m']]['DIST_m']:+.2f} m).")
    if "force" in ms:
        f = ms["force"]
        beat = [n for n, v in ms.items() if n not in ("force", "no") and v["OCC"] < f["OCC"] and v["INT"] < f["INT"]]
        text += (" Better than the tuned force on both OCC and INT: " + ", ".join(
            f"{n} ({ms[n]['OCC']:.3f} / {ms[n]['INT']:.3f}, DIST {ms[n]['DIST_m']:+.2f} m)" for n in beat) + "."
                 if beat else " No method beats the tuned force on both OCC and INT.")
    return text


def _section_verdict(page: Page, evals: list[EvalInput]) -> None:
    page.h(2, "Verdict", "verdict")
    page.p(" ".join(verdict(ev.metrics) for ev in evals))
    cols = ("OCC", "INT", "DIST_m")
    methods = list(dict.fromkeys(n for ev in evals for n in ev.metrics["methods"]))
    rows = [[n] + [fmt(ev.metrics["methods"][n][c]) if n in ev.metrics["methods"] else "–"
                   for ev in evals for c in cols] for n in methods]
    page.table(["method"] + [f"{ev.key} {c}" for ev in evals for c in ("OCC", "INT", "DIST (m)")], rows)


def _section_table2(page: Page, evals: list[EvalInput]) -> None:
    from rllabel.evaluation.harness import CALIBRATION_NBA, PAPER_TABLE2

    page.h(2, "Table 2: OCC, INT and DIST beside the paper", "table2")
    page.p("OCC: distinct objects and labels a label occludes per physics step (own object not counted); INT: other "
           "leader lines its leader line crosses per step; DIST: extra path of a label over its object per scene (m). "
           "The paper's Force is the published plane Hedgehog force model, which rllabel "
           "re-implements as 'force-published'; 'force' is rllabel's stronger tuned baseline.")
    cols = ("OCC", "INT", "DIST_m")
    head = ["method"] + [f"{ev.key} {c}" for ev in evals for c in ("OCC", "INT", "DIST (m)")]
    methods = list(dict.fromkeys(n for ev in evals for n in ev.metrics["methods"]))
    rows = []
    for name in methods:
        row = [name]
        for ev in evals:
            m = ev.metrics["methods"].get(name)
            row += [(fmt(m[c]), f"{ev.key}|{name}|{c}") if m and c in m else "–" for c in cols]
        rows.append(row)
    for pk, label in PAPER_NAMES.items():
        row = [f"paper: {label}"]
        for ev in evals:
            p = PAPER_TABLE2.get(ev.key.split("#")[0].lower(), {}).get(pk)
            row += [f"{v:.2f}" for v in p] if p else ["n/a"] * 3
        rows.append(row)
    if any(ev.key == "nba" and ev.metrics.get("split") == "test" for ev in evals):
        for k, vals in CALIBRATION_NBA.items():
            row = [f"calibration: {k} (authors' geometry re-run)"]
            for ev in evals:
                row += [f"{v:.3f}" for v in vals] if ev.key == "nba" else ["–"] * 3
            rows.append(row)
    page.table(head, rows)
    # Ratios to the published force model, the comparison that is fair to the paper's unpublished aggregation.
    rrows = []
    for ev in evals:
        fp = ev.metrics["methods"].get("force-published")
        if not fp:
            continue
        for name, m in ev.metrics["methods"].items():
            rrows.append([ev.key, name] + [fmt(m[c] / fp[c]) if fp.get(c) else "n/a" for c in cols])
        pr = PAPER_RATIOS.get(ev.key.split("#")[0].lower())
        if pr:
            rrows.append([ev.key, "paper: RL-Label / Force"] + [f"{v:.2f}" for v in pr])
    if rrows:
        page.table(["data set", "method", "OCC / force-published", "INT / force-published", "DIST / force-published"],
                   rrows, caption="Ratios to force-published (the paper's comparison is RL-Label / Force)")
    else:
        page.note("No evaluation holds 'force-published', so there are no ratios to the paper's Force baseline.")


def _section_metrics(page: Page, evals: list[EvalInput]) -> None:
    from rllabel.geometry.metrics import METRICS

    page.h(2, "Every metric of the harness, with 95 % confidence intervals", "metrics")
    page.p("Each cell: the pooled value over the evaluated scenes, and below it the t-interval of the per-scene mean "
           "(a t-interval over scenes). occluded_area: fraction of a panel hidden; jitter: screen acceleration of a label relative "
           "to its object; readable: fraction of label-frames in a still, unoccluded run of at least 0.5 s.")
    for ev in evals:
        rows = []
        for name, m in ev.metrics["methods"].items():
            rows.append([name] + [(fmt(m.get(k)), f"{ev.key}|{name}|{k}") for k in METRICS])
            rows.append([f"{name} 95 % CI"] + [(fmt_ci(m.get(f"{k}_ci95")), f"{ev.key}|{name}|{k}_ci95") for k in METRICS])
        page.table(["method"] + [METRIC_LABELS[k] for k in METRICS], rows,
                   caption=f"{ev.key}: {ev.metrics.get('split', '?')} scenes {ev.metrics.get('scenes', [])}")


def _section_distributions(page: Page, evals, img: Path, notes) -> None:
    page.h(2, "Per-scene distributions", "distributions")
    shown = False
    for ev in evals:
        if not ev.per_scene:
            continue
        name = f"per_scene_{_safe(ev.key)}.png"
        if plot_per_scene(ev, img / name):
            page.img(f"img/{name}", f"{ev.key}: per-scene values of every metric, per method")
            shown = True
    if not shown:
        page.note("No per_scene.csv in any evaluation folder: no distributions.")


def _section_training(page: Page, runs: list[dict], img: Path, summary: dict) -> None:
    page.h(2, "Training curves (Figure 9)", "training")
    if not runs:
        page.note("No training logs given (rllabel report --runs RUNDIR ...), so no training curves.")
        return
    plot_training(runs, img / "training.png")
    page.img("img/training.png", "mean reward per label decision over training, and validation metrics")
    rows = []
    for r in runs:
        obj = r["val"]["objective"]
        best = float(np.nanmin(obj)) if np.isfinite(obj).any() else float("nan")
        rows.append([r["name"], str(len(r["step"])), f"{int(np.nanmax(r['step'])):,}" if len(r["step"]) else "0",
                     fmt(r["reward"][-1] if len(r["reward"]) else float("nan")), fmt(best)])
    page.table(["run", "iterations", "agent decisions", "last train/reward", "best val/objective"], rows)
    summary["runs"] = [r["path"] for r in runs]


def _section_heatmaps(page: Page, evals, img: Path, opt: ReportOptions, summary: dict, log) -> None:
    page.h(2, "Value heatmaps (Figure 10)", "heatmaps")
    candidates = [(ev, n, m) for ev in evals for n, m in _rl_methods(ev)]
    if not candidates:
        page.note("No learned (rl) method in the evaluations, so no value heatmaps.")
        return
    for ev, name, m in candidates:
        why = _heatmaps_for(page, ev, name, m, img, opt, log)
        if why:
            page.note(f"{ev.key} / {name}: no value heatmap: {why}")


def _heatmaps_for(page: Page, ev: EvalInput, name: str, m: dict, img: Path, opt: ReportOptions, log) -> str:
    ck = _checkpoint_path(m.get("checkpoint"), ev.folder)
    if ck is None:
        return f"checkpoint {m.get('checkpoint')} not found"
    if ev.dataset is None:
        return "the data set cannot be loaded here"
    try:
        from rllabel.envs import config_for
        from rllabel.evaluation.heatmap import save_heatmap_png, value_heatmap
        from rllabel.models.policy import load_checkpoint

        state = load_checkpoint(str(ck))
    except Exception as err:  # noqa: BLE001
        return f"{type(err).__name__}: {err}"
    if "critic" not in state:
        return f"{ck.name} holds no critic (only checkpoints written by rllabel train have one)"
    residual = bool(state.get("residual_force"))
    scenes = ev.metrics.get("scenes", [])
    if not scenes:
        return "no scenes"
    scene = scenes[min(opt.render_scene, len(scenes) - 1)]
    cfg = config_for(ev.dataset)
    done, tried, last = 0, 0, ""
    t0 = time.perf_counter()
    srcs = []
    for label in range(64):
        if done >= opt.heatmap_labels or tried >= opt.heatmap_labels + 4:
            break
        try:
            hm = value_heatmap(str(ck), ev.dataset, cfg, scene, label, opt.heatmap_step, opt.heatmap_grid)
        except RLLabelError as err:
            last = str(err)
            if "does not exist" in last:
                break
            tried += 1
            continue
        except Exception as err:  # noqa: BLE001
            return f"{type(err).__name__}: {err}"
        fname = f"heatmap_{_safe(ev.key)}_{_safe(name)}_l{label}.png"
        save_heatmap_png(hm, str(img / fname))
        srcs.append((fname, label, hm))
        done += 1
        tried += 1
    if not srcs:
        return last or "no label could be tried"
    log(f"heatmaps {ev.key}/{name}: {done} labels in {time.perf_counter() - t0:.1f} s")
    page.p(f"{ev.key} / {name}: the critic's one-step look-ahead value r + γV(s') of every action on a "
           f"{opt.heatmap_grid} x {opt.heatmap_grid} grid of [-1, 1]², scene {scene}, decision {opt.heatmap_step}; "
           "the other labels take the policy's actions."
           + (" The policy is a residual one: the grid is the correction added to the force baseline's action."
              if residual else ""))
    page.row([(f"img/{fname}", f"{ev.key} {name}: label {label}, policy action "
               f"({hm['policy_action'][0]:+.2f}, {hm['policy_action'][1]:+.2f})") for fname, label, hm in srcs])
    return ""


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


def _section_renders(page: Page, evals, img: Path, opt: ReportOptions, summary: dict, log) -> None:
    page.h(2, "What the methods do", "renders")
    if not opt.render:
        page.note("Rendering was switched off (--no-render): no frames, clips or pixel measurements.")
        return
    jobs = []  # (ev, method, scene, rollout path)
    for ev in evals:
        scenes = ev.metrics.get("scenes", [])
        for name in ev.metrics["methods"]:
            folder = ev.folder / "rollouts" / name
            have = [s for s in scenes if (folder / f"{s}.npz").is_file()]
            if not have:
                ev.notes.append(f"{ev.key} / {name}: no rollouts in {folder}, so no frames, clip or pixel measurements.")
                continue
            jobs.append((ev, name, have))
    try:
        results = _render_all(jobs, img, opt, summary)
    except Exception as err:  # noqa: BLE001 - no OpenGL, a broken driver: the tables stand without renders
        page.note(f"Rendering failed ({type(err).__name__}: {err}); set MUJOCO_GL=egl (or osmesa) for offscreen "
                  "rendering. No frames, clips or pixel measurements.")
        for ev in evals:
            for n in ev.notes:
                page.note(n)
        return
    page.p("MuJoCo offscreen renders from the viewer's camera of a recorded test scene: players (boxes, coloured by "
           "team), label panels turned towards the camera and leader lines (drawn thicker than the physical 1.5 cm "
           f"tendon). A strip of {opt.strip_frames} frames over the scene at {opt.strip_size[0]} x {opt.strip_size[1]} "
           f"(click for full size) and a {opt.gif_frames}-frame clip at {opt.gif_size[0]} x {opt.gif_size[1]}, "
           f"one frame every {opt.gif_stride * 0.02:.2f} s, played at that rate.")
    for ev in evals:
        page.h(3, ev.key)
        for n in ev.notes:
            page.note(n)
        for r in results.get(ev.key, []):
            page.h(4, f"{r['method']} (scene {r['scene']})")
            page.strip(r["strip"], r["captions"], f"{ev.key} {r['method']}")
            page.img(r["gif"], f"{ev.key} {r['method']}: clip from t = {r['gif_t0']:.1f} s", "640px")
    _section_pixels(page, img, opt, summary)


def _render_all(jobs, img: Path, opt: ReportOptions, summary: dict) -> dict:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tqdm import tqdm

    from rllabel.evaluation.render import RolloutRenderer, Timer, load_rollout, ray_occlusion, save_gif, save_jpeg

    total = 0
    plan = []
    for ev, name, have in jobs:
        seg_scenes = have if opt.seg_scenes is None else have[:max(opt.seg_scenes, 0)]
        scenes = ev.metrics.get("scenes", [])
        show = scenes[min(opt.render_scene, len(scenes) - 1)] if scenes else have[0]
        show = show if show in have else have[0]
        plan.append((ev, name, have, seg_scenes, show))
        total += opt.strip_frames + opt.gif_frames + opt.seg_frames * len(seg_scenes)
    bar = tqdm(total=total, desc="rendering", unit="frame", disable=not (opt.progress and sys.stderr.isatty()), file=sys.stderr,
               dynamic_ncols=True)
    timer = Timer()
    renderers: dict = {}
    results: dict = {}
    try:
        for ev, name, have, seg_scenes, show in plan:
            lay, kind, grid = _layout(ev), _kind(ev), _ray_grid(ev)
            pix = {"hidden": [], "occ": []}
            ray = {"area": [], "occ": []}
            strip, captions, gif, gif_t0 = [], [], "", 0.0
            for scene in dict.fromkeys([show, *seg_scenes]):
                ro = load_rollout(ev.folder / "rollouts" / name / f"{scene}.npz")
                n_slots = ro["object_pos"].shape[1]
                key = (kind, n_slots, lay)
                if key not in renderers:
                    renderers[key] = (RolloutRenderer(kind, n_slots, lay), RolloutRenderer(kind, n_slots, lay, segmentation=True))
                pic, seg = renderers[key]
                teams = None
                if ev.dataset is not None and 0 <= scene < len(ev.dataset.scenes):
                    teams = ev.dataset.scenes[scene].teams
                pic.set_teams(teams, n_slots)
                steps_total = ro["object_pos"].shape[0]
                seg_steps = _spread(steps_total, opt.seg_frames)
                if scene in seg_scenes:
                    for s in seg_steps:
                        r = seg.pixel_occlusion(ro, int(s), *opt.seg_size, min_pixels=opt.seg_min_pixels)
                        pix["hidden"].append(r["hidden"])
                        pix["occ"].append(r["occ"])
                        bar.update(1)
                    rr = ray_occlusion(ro, seg_steps, lay, grid)
                    ray["area"].append(rr["area"].ravel())
                    ray["occ"].append(rr["occ"].ravel())
                if scene == show:
                    # The strip's frames are among the measured ones (evenly chosen from them).
                    pick = seg_steps[np.unique(np.linspace(0, len(seg_steps) - 1, opt.strip_frames).round().astype(int))]
                    dt = float(ro["dt"])
                    for s in pick:
                        fname = f"frame_{_safe(ev.key)}_{_safe(name)}_{scene}_{int(s):04d}.jpg"
                        save_jpeg(pic.picture(ro, int(s), *opt.strip_size, highlight=True, grid=grid), img / fname)
                        strip.append(f"img/{fname}")
                        captions.append(f"t = {s * dt:.1f} s")
                        bar.update(1)
                    bar.update(max(opt.strip_frames - len(pick), 0))
                    span = opt.gif_frames * opt.gif_stride
                    start = max(0, min(steps_total - span, steps_total // 3))
                    steps = np.arange(start, steps_total, opt.gif_stride)[:opt.gif_frames]
                    frames = []
                    for s in steps:
                        frames.append(pic.picture(ro, int(s), *opt.gif_size, highlight=True, grid=grid))
                        bar.update(1)
                    bar.update(max(opt.gif_frames - len(steps), 0))
                    fname = f"clip_{_safe(ev.key)}_{_safe(name)}_{scene}.gif"
                    save_gif(frames, img / fname, fps=1.0 / (opt.gif_stride * dt))
                    gif, gif_t0 = f"img/{fname}", start * dt
            results.setdefault(ev.key, []).append({"method": name, "scene": show, "strip": strip,
                                                   "captions": captions, "gif": gif, "gif_t0": gif_t0})
            if pix["hidden"]:
                summary["pixel_vs_ray"].append(_compare(ev.key, name, seg_scenes, opt.seg_frames, pix, ray))
    finally:
        bar.close()
        for pic, seg in renderers.values():
            for k, v in pic.timer.seconds.items():
                timer.add(k, v, pic.timer.counts[k])
            for k, v in seg.timer.seconds.items():
                timer.add(k, v, seg.timer.counts[k])
            pic.close()
            seg.close()
    summary["render_ms_per_frame"] = timer.ms_per_frame()
    summary["render_frames"] = dict(timer.counts)
    return results


def _spread(steps_total: int, count: int) -> np.ndarray:
    """``count`` physics steps evenly over the scene, skipping its first second (every label starts at rest)."""
    first = min(50, steps_total // 10)
    return np.unique(np.linspace(first, steps_total - 1, max(count, 1)).round().astype(int))


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    if a.size < 3 or np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def _compare(key, method, scenes, frames, pix, ray) -> dict:
    ph, po = np.concatenate([np.ravel(x) for x in pix["hidden"]]), np.concatenate([np.ravel(x) for x in pix["occ"]])
    ra, ro = np.concatenate(ray["area"]), np.concatenate(ray["occ"])
    ok_a = np.isfinite(ph) & np.isfinite(ra)
    ok_o = np.isfinite(po) & np.isfinite(ro)
    return {
        "dataset": key, "method": method, "scenes": list(scenes), "frames_per_scene": frames,
        "label_frames": int(ok_o.sum()),
        "pixel_hidden": float(ph[ok_a].mean()) if ok_a.any() else float("nan"),
        "ray_occluded_area": float(ra[ok_a].mean()) if ok_a.any() else float("nan"),
        "corr_hidden_area": _corr(ph[ok_a], ra[ok_a]),
        "pixel_OCC": float(po[ok_o].mean()) if ok_o.any() else float("nan"),
        "ray_OCC": float(ro[ok_o].mean()) if ok_o.any() else float("nan"),
        "corr_OCC": _corr(po[ok_o], ro[ok_o]),
        "agree_OCC": float((po[ok_o] == ro[ok_o]).mean()) if ok_o.any() else float("nan"),
        "_pix_hidden": ph[ok_a], "_ray_area": ra[ok_a], "_pix_occ": po[ok_o], "_ray_occ": ro[ok_o],
    }


def _section_pixels(page: Page, img: Path, opt: ReportOptions, summary: dict) -> None:
    page.h(2, "Pixel-accurate occlusion against the ray-cast metrics", "pixels")
    rows = summary["pixel_vs_ray"]
    if not rows:
        page.note("No segmentation measurements (no rollouts to render).")
        return
    w, h = opt.seg_size
    page.p(f"On {opt.seg_frames} frames per scene and method (the strip's frames among them), MuJoCo segmentation "
           f"renders at {w} x {h} measure per label: (a) the fraction of its panel hidden from the viewer, 1 - visible "
           "panel pixels / pixels of its projected quadrilateral (clipped to the screen), with player boxes and other "
           "panels as occluders, against the ray-cast occluded_area (8 x 8 lines of sight) on the same frames; (b) the "
           "number of distinct other panels and other players' ray colliders it hides (what shows where the panel was "
           f"when the label alone is removed; at least {opt.seg_min_pixels} px each), against the ray-cast OCC (3 x 3 "
           "rays, first hit) on the same frames. Correlations are over label-frames.")
    page.table(["data set", "method", "scenes", "label-frames", "pixel hidden fraction", "ray occluded_area",
                "correlation", "pixel OCC", "ray OCC", "correlation", "same count"],
               [[r["dataset"], r["method"], str(len(r["scenes"])), str(r["label_frames"]), fmt(r["pixel_hidden"]),
                 fmt(r["ray_occluded_area"]), fmt(r["corr_hidden_area"]), fmt(r["pixel_OCC"]), fmt(r["ray_OCC"]),
                 fmt(r["corr_OCC"]), fmt(r["agree_OCC"])] for r in rows])
    plot_pixel_vs_ray(rows, img / "pixel_vs_ray.png")
    page.img("img/pixel_vs_ray.png", "per label-frame: pixel-measured against ray-cast occlusion (points jittered on the right)")
