"""``rllabel eval --suite unseen``: placers on scenes that no training, tuning or selection has seen.

The shipped policies were trained, selected and compared on the two data sets' own scenes at the authors' one
viewpoint; users deploy on their own. A suite file (``suites/<name>.toml`` beside this module, committed) fixes
every entry and its parameters, so that the same command measures the same scenes on every machine and a later
training on procedural scenes knows what it must never draw (the ``test`` part) and what it may select on (the
``val`` part). Each entry's scenes are built here from the file's parameters alone (pure functions of them and of
the public data), then :func:`rllabel.evaluation.harness.evaluate` scores every method on them, writing
``<out>/<entry>/`` as ``rllabel eval --out`` does. ``<out>/suite.json`` and ``<out>/suite.md`` collect OCC / INT /
DIST per method and entry and, for the entries in the win condition, a paired per-scene 95 % t-interval of each
method's difference to ``force`` and to ``authors``. They are rewritten after every entry, so an interrupted run
keeps what finished.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rllabel.errors import RLLabelError

SUITES_DIR = Path(__file__).with_name("suites")
PARTS = ("test", "val", "all")
BUILDS = ("eth", "viewpoint", "density", "synthetic", "fold")
RIVALS = ("force", "authors")
"""The methods every other method is paired against on the win entries."""
AUTHORS_PITCH = 45.0


class SuiteError(RLLabelError):
    """A suite that does not exist or whose file does not say what the suite needs."""


@dataclass(frozen=True)
class Entry:
    """One line of a suite: how its scenes are built, whether it is test or validation, and if it counts."""

    name: str
    part: str
    win: bool
    build: str
    params: dict = field(default_factory=dict)
    """The entry's other keys, exactly as the file gives them (the builder's arguments)."""


@dataclass(frozen=True)
class Suite:
    name: str
    path: Path
    interval: str
    entries: tuple[Entry, ...]

    def select(self, part: str = "test", names: list[str] | None = None) -> list[Entry]:
        """The entries of ``part`` ('test', 'val' or 'all'), optionally only those named (in file order)."""
        if part not in PARTS:
            raise SuiteError(f"unknown suite part {part!r}; expected one of {', '.join(PARTS)}")
        if names:
            unknown = [n for n in names if n not in {e.name for e in self.entries}]
            if unknown:
                raise SuiteError(f"suite {self.name} has no entry {unknown[0]!r}; its entries: "
                                 + ", ".join(e.name for e in self.entries))
        return [e for e in self.entries if (part == "all" or e.part == part) and (not names or e.name in names)]


# ------------------------------------------------------------------------------------------------ the suite file

def suite_path(spec: str) -> Path:
    """A suite by name (``unseen``: ``suites/unseen.toml``) or the path of a suite file."""
    p = Path(spec).expanduser()
    if p.suffix == ".toml":
        if not p.is_file():
            raise SuiteError(f"suite file {spec} does not exist")
        return p
    q = SUITES_DIR / f"{spec}.toml"
    if not q.is_file():
        known = sorted(f.stem for f in SUITES_DIR.glob("*.toml"))
        raise SuiteError(f"unknown suite {spec!r}; expected one of {', '.join(known)} or a .toml file")
    return q


def load_suite(spec: str) -> Suite:
    """Parse and check a suite file: every entry named once, with a known part, win flag and builder."""
    path = suite_path(spec)
    try:
        doc = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise SuiteError(f"suite file {path} is not valid TOML ({err})") from None
    if doc.get("format") != 1:
        raise SuiteError(f"suite file {path}: 'format = 1' is missing (got {doc.get('format')!r})")
    raw = doc.get("entry")
    if not isinstance(raw, list) or not raw:
        raise SuiteError(f"suite file {path} has no [[entry]] tables")
    entries, seen = [], set()
    for k, item in enumerate(raw):
        entry = _entry(item, f"suite file {path}, entry {k + 1}")
        if entry.name in seen:
            raise SuiteError(f"suite file {path}: entry name {entry.name!r} is given twice")
        seen.add(entry.name)
        entries.append(entry)
    interval = doc.get("interval", "t")
    if interval != "t":
        raise SuiteError(f"suite file {path}: interval must be \"t\" (the paired Student-t over scenes), got {interval!r}")
    return Suite(str(doc.get("name", path.stem)), path, interval, tuple(entries))


def _entry(item, where: str) -> Entry:
    if not isinstance(item, dict):
        raise SuiteError(f"{where} is not a table")
    missing = [k for k in ("name", "part", "win", "build") if k not in item]
    if missing:
        raise SuiteError(f"{where} lacks {', '.join(missing)}")
    name, part, win, build = item["name"], item["part"], item["win"], item["build"]
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise SuiteError(f"{where}: name must be a plain folder name, got {name!r}")
    if part not in ("test", "val"):
        raise SuiteError(f"{where} ({name}): part must be \"test\" or \"val\", got {part!r}")
    if not isinstance(win, bool):
        raise SuiteError(f"{where} ({name}): win must be true or false, got {win!r}")
    if build not in BUILDS:
        raise SuiteError(f"{where} ({name}): unknown build {build!r}; expected one of {', '.join(BUILDS)}")
    params = {k: v for k, v in item.items() if k not in ("name", "part", "win", "build")}
    entry = Entry(name, part, win, build, params)
    _check_params(entry, where)
    return entry


REQUIRED = {"eth": ("file", "windows"), "viewpoint": ("dataset", "scenes"), "density": ("dataset", "factor", "merge"),
            "synthetic": ("objects", "seeds"), "fold": ("dataset", "recording", "scenes")}
OPTIONAL = {"viewpoint": ("yaw", "pitch", "distance")}


def _check_params(entry: Entry, where: str) -> None:
    """Every parameter the builder needs, of the right type, and nothing it would silently ignore."""
    need, allowed = REQUIRED[entry.build], REQUIRED[entry.build] + OPTIONAL.get(entry.build, ())
    p = entry.params
    bad = [k for k in need if k not in p] or [k for k in p if k not in allowed]
    if bad:
        raise SuiteError(f"{where} ({entry.name}): build {entry.build!r} takes {', '.join(allowed)}; "
                         f"{'missing' if bad[0] in need else 'unknown key'} {bad[0]!r}")
    ints = lambda v: isinstance(v, list) and v and all(isinstance(x, int) and not isinstance(x, bool) for x in v)
    num = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
    checks = {
        "windows": ints, "seeds": ints, "file": lambda v: isinstance(v, str) and v,
        "dataset": lambda v: v in ("nba", "stu"), "recording": lambda v: isinstance(v, str) and v,
        "scenes": (lambda v: v in ("test", "val")) if entry.build == "viewpoint" else ints,
        "yaw": num, "pitch": num, "distance": num, "objects": lambda v: isinstance(v, int) and v >= 1,
        "factor": lambda v: num(v) and v > 1, "merge": lambda v: isinstance(v, list) and v and all(
            ints(m) and len(m) >= 2 for m in v),
    }
    for key, value in p.items():
        if not checks[key](value):
            raise SuiteError(f"{where} ({entry.name}): bad value for {key!r}: {value!r}")


# --------------------------------------------------------------------------------------------- scene builders

@dataclass
class Built:
    """An entry made concrete: the data set and split to score, and the task changes (the viewpoint)."""

    dataset: object
    split: str
    overrides: dict = field(default_factory=dict)
    labels: list = field(default_factory=list)
    """What each scored scene is, in the file's words (a window's first frame, a scene number, a seed)."""


def build_entry(entry: Entry) -> Built:
    """The scenes of ``entry``, made from its parameters and the public data (never from anything else)."""
    return {"eth": _build_eth, "viewpoint": _build_viewpoint, "density": _build_density,
            "synthetic": _build_synthetic, "fold": _build_fold}[entry.build](entry)


def _split_of(entry: Entry, num: int, scored: list[int]) -> dict:
    """Splits that put the scored scenes under the entry's part and every other scene under train."""
    rest = [i for i in range(num) if i not in set(scored)]
    other = "val" if entry.part == "test" else "test"
    return {entry.part: sorted(scored), other: [], "train": rest}


def _real(name: str, entry: Entry):
    from rllabel.data import load_dataset

    ds = load_dataset(name)
    if ds.synthetic:
        raise SuiteError(f"suite entry {entry.name} needs the public {name} data ({ds.notice.split(':')[0]}); "
                         "run 'rllabel data download'")
    return ds


def _build_eth(entry: Entry) -> Built:
    """The listed 376-frame windows of an ETH/UCY file, as ``rllabel eval --dataset FILE`` cuts it."""
    from rllabel.data import data_root, load_dataset
    from rllabel.data.registry import Dataset

    root = data_root()
    path = (root / entry.params["file"]) if root is not None else None
    if path is None or not path.is_file():
        raise SuiteError(f"suite entry {entry.name} needs {entry.params['file']} in the data folder; run "
                         "'rllabel data download eth'")
    src = load_dataset(str(path))
    by_start = {int(s.meta.get("start_frame", -1)): k for k, s in enumerate(src.scenes)}
    missing = [w for w in entry.params["windows"] if w not in by_start]
    if missing:
        raise SuiteError(f"suite entry {entry.name}: {path} has no window starting at frame {missing[0]} "
                         f"(its windows start at {sorted(by_start)})")
    scored = [by_start[w] for w in entry.params["windows"]]
    ds = Dataset(entry.name, src.kind, list(src.scenes), _split_of(entry, len(src.scenes), scored), source=str(path))
    return Built(ds, entry.part, labels=[f"frame {w}" for w in entry.params["windows"]])


def _build_viewpoint(entry: Entry) -> Built:
    """The data set's test (or validation) scenes seen with the head turned or the viewer moved."""
    p = entry.params
    src = _real(p["dataset"], entry)
    yaw, pitch = float(p.get("yaw", 0.0)), AUTHORS_PITCH + float(p.get("pitch", 0.0))
    overrides = {"yaw_range": (yaw, yaw), "pitch_range": (pitch, pitch), "view_distance": float(p.get("distance", 0.0))}
    ds = replace(src, name=entry.name)
    ids = ds.splits[p["scenes"]]
    return Built(ds, p["scenes"], overrides, labels=[f"{p['dataset']} {i}" for i in ids])


def merge_objects(scene, donors: list, count: int, donor_ids: list[int]):
    """``scene`` with ``count`` objects of ``donors`` added (donor after donor, each in its object order).

    The added objects keep their tracks and get new ids ``<id>@<donor scene>``; the scene's own objects come
    first and are unchanged. Raises :class:`SuiteError` when the donors hold fewer than ``count`` objects.
    """
    from rllabel.data.trajectories import Trajectories

    picked = []  # (donor scene, object index, new id)
    for donor, k in zip(donors, donor_ids):
        if donor.num_frames != scene.num_frames:
            raise SuiteError(f"donor scene {k} has {donor.num_frames} frames, the scene {scene.num_frames}")
        picked += [(donor, j, f"{donor.ids[j]}@{k}") for j in range(donor.num_objects)][:count - len(picked)]
    if len(picked) < count:
        raise SuiteError(f"donor scenes {donor_ids} hold {len(picked)} objects, {count} are needed")
    pos = np.concatenate([scene.positions] + [d.positions[:, [j]] for d, j, _ in picked], axis=1)
    pres = np.concatenate([scene.present] + [d.present[:, [j]] for d, j, _ in picked], axis=1)
    teams = None if scene.teams is None else scene.teams + tuple((d.teams or ("",) * d.num_objects)[j]
                                                                 for d, j, _ in picked)
    names = None if scene.names is None else scene.names + tuple((d.names or d.ids)[j] for d, j, _ in picked)
    return Trajectories(pos, pres, scene.dt, scene.ids + tuple(i for _, _, i in picked), names, teams,
                        source=f"{scene.source} + objects of scenes {donor_ids}",
                        meta={**scene.meta, "merged_from": list(donor_ids), "added_objects": count})


def added_count(num_objects: int, factor: float) -> int:
    """round((factor - 1) x N), halves rounded up (so 1.5 x 17 objects adds 9, not Python's banker's 8)."""
    return int(math.floor((factor - 1.0) * num_objects + 0.5))


def _build_density(entry: Entry) -> Built:
    """Test scenes with the objects of other test scenes added (``merge``: [scene, donor, ...])."""
    p = entry.params
    src = _real(p["dataset"], entry)
    scenes = list(src.scenes)
    scored = []
    for scene_id, *donor_ids in p["merge"]:
        for k in (scene_id, *donor_ids):
            if k not in src.splits["test"]:
                raise SuiteError(f"suite entry {entry.name}: scene {k} is not a {p['dataset']} test scene "
                                 f"({src.splits['test']}); density entries merge test scenes only")
        base = src.scenes[scene_id]
        scenes[scene_id] = merge_objects(base, [src.scenes[k] for k in donor_ids],
                                         added_count(base.num_objects, p["factor"]), donor_ids)
        scored.append(scene_id)
    from rllabel.data.registry import Dataset

    ds = Dataset(entry.name, src.kind, scenes, _split_of(entry, len(scenes), scored), source=src.source)
    return Built(ds, entry.part, labels=[f"{p['dataset']} {m[0]} + {m[1:]}" for m in p["merge"]])


def _build_synthetic(entry: Entry) -> Built:
    """Court-like synthetic scenes of ``objects`` objects, one per seed (NBA settings)."""
    from rllabel.data.registry import Dataset
    from rllabel.data.synthetic import synthetic_scene

    p = entry.params
    scenes = [synthetic_scene(p["objects"], seed=s) for s in p["seeds"]]
    ds = Dataset(entry.name, "court", scenes, _split_of(entry, len(scenes), list(range(len(scenes)))), synthetic=True,
                 source=f"rllabel.data.synthetic.synthetic_scene({p['objects']}, seed in {p['seeds']})")
    return Built(ds, entry.part, labels=[f"seed {s}" for s in p["seeds"]])


def _build_fold(entry: Entry) -> Built:
    """One recording's STU scenes (a leave-one-recording-out fold); the file's recording name is checked."""
    p = entry.params
    src = _real(p["dataset"], entry)
    for k in p["scenes"]:
        if not 0 <= k < len(src.scenes):
            raise SuiteError(f"suite entry {entry.name}: no scene {k} in {p['dataset']}")
        rec = src.scenes[k].meta.get("recording")
        if rec != p["recording"]:
            raise SuiteError(f"suite entry {entry.name}: {p['dataset']} scene {k} comes from {rec}, not "
                             f"{p['recording']}")
    ds = _renamed(src, entry, p["scenes"])
    return Built(ds, entry.part, labels=[f"{p['dataset']} {k}" for k in p["scenes"]])


def _renamed(src, entry: Entry, scored: list[int]):
    """``src`` renamed to the entry, with the scored scenes as the entry's part."""
    return replace(src, name=entry.name, splits=_split_of(entry, len(src.scenes), scored))


# ------------------------------------------------------------------------------------------------------ running

def _with_shipped(items: list[str], kind: str) -> str:
    """The method list of one entry: a bare ``rl`` is the shipped policy of the entry's kind."""
    from rllabel.resources import shipped_policy

    shipped = shipped_policy("stu" if kind == "campus" else "nba")
    return ",".join(f"rl={shipped}" if item == "rl" else item for item in items)


def suite_methods(spec: str) -> list[str]:
    """Check a ``--methods`` list once, before anything runs: known names, and every file the user names exists."""
    from rllabel.evaluation.harness import parse_methods, takes_checkpoint

    items = [s.strip() for s in spec.split(",") if s.strip()]
    for _, kind, ckpt in parse_methods(_with_shipped(items, "court")):
        if ckpt and takes_checkpoint(kind) and not Path(ckpt).is_file():
            raise SuiteError(f"checkpoint {ckpt} does not exist")
    return items


def not_applicable(method: tuple, dataset) -> str | None:
    """Why ``method`` cannot run on an entry's scenes (the authors' model or a policy of the other kind), or None."""
    from rllabel.envs import config_for
    from rllabel.evaluation.harness import takes_checkpoint
    from rllabel.profiles import profile

    _, kind, ckpt = method
    try:
        if kind == "authors":
            from rllabel.models.authors import resolve_model

            resolve_model(ckpt, profile(dataset).key)
        elif takes_checkpoint(kind):
            if not Path(ckpt).is_file():
                return f"{ckpt} is missing"
            from rllabel.models.policy import load_policy

            load_policy(ckpt, config_for(dataset), dataset=dataset.kind)
    except RLLabelError as err:
        return str(err)
    return None


def _per_scene(path: Path) -> dict:
    """{method: {scene: {metric: value}}} from a harness ``per_scene.csv``."""
    out: dict = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            out.setdefault(row["method"], {})[int(row["scene"])] = {k: float(v) for k, v in row.items()
                                                                    if k not in ("method", "scene")}
    return out


def paired(per: dict, method: str, rival: str, keys=("OCC", "INT")) -> dict:
    """Mean and 95 % Student-t interval over scenes of the per-scene difference ``method - rival``."""
    from rllabel.geometry.metrics import t_interval

    scenes = sorted(set(per[method]) & set(per[rival]))
    out = {"scenes": len(scenes)}
    for key in keys:
        d = [per[method][s][key] - per[rival][s][key] for s in scenes]
        out[key] = {"mean": float(np.mean(d)), "ci95": t_interval(d)}
    return out


def run_entry(entry: Entry, items: list[str], out: Path, seed: int = 0, log=print, frame: str | None = None) -> dict:
    """Build one entry's scenes, score every applicable method on them, and summarise it for suite.json."""
    from rllabel.evaluation.harness import evaluate, parse_methods
    from rllabel.profiles import profile

    built = build_entry(entry)
    ds = built.dataset
    record = {"name": entry.name, "part": entry.part, "win": entry.win, "build": entry.build, "params": entry.params,
              "kind": ds.kind, "profile": profile(ds).key, "scenes": built.labels, "overrides": built.overrides,
              "methods": {}, "not_applicable": {}, "paired": {}}
    runnable = []
    for m in parse_methods(_with_shipped(items, ds.kind)):
        why = not_applicable(m, ds)
        if why:
            record["not_applicable"][m[0]] = why
        else:
            runnable.append(m)
    if not runnable:
        return record
    result = evaluate(ds, built.split, runnable, str(out / entry.name), seed=seed, log=log,
                      config_overrides=built.overrides, frame=frame)
    for name, v in result["methods"].items():
        record["methods"][name] = {k: v[k] for k in ("OCC", "INT", "DIST_m", "OCC_ci95", "INT_ci95", "DIST_m_ci95")}
        if "checkpoint" in v:
            record["methods"][name]["checkpoint"] = v["checkpoint"]
    record["timings"] = result["meta"]["timings"]
    if entry.win:
        per = _per_scene(out / entry.name / "per_scene.csv")
        record["paired"] = {m: {r: paired(per, m, r) for r in RIVALS if r in per and r != m} for m in per}
    return record


def run_suite(spec: str, out_dir: str, methods: str = "no,force,authors,rl", part: str = "test",
              entries: list[str] | None = None, seed: int = 0, log=print, frame: str | None = None) -> dict:
    """Run a suite's entries of ``part``; write ``<out>/<entry>/``, ``suite.json`` and ``suite.md`` (after each entry).

    ``frame``: the camera rllabel's learned policies observe through (``harness.evaluate``)."""
    from rllabel.evaluation.harness import git_revision

    suite = load_suite(spec)
    chosen = suite.select(part, entries)
    if not chosen:
        raise SuiteError(f"suite {suite.name} has no {part} entries" + (f" among {entries}" if entries else ""))
    items = suite_methods(methods)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SuiteError(f"--out {out} is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    summary = {"suite": suite.name, "file": str(suite.path), "part": part, "methods": items, "interval": suite.interval,
               "entries": [], "pending": [e.name for e in chosen],
               "meta": {"git": git_revision(), "seed": seed, "frame": frame or "each policy's own",
                        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}}
    _write(out, summary)
    for entry in chosen:
        log(f"== {entry.name} ({entry.part}{', win' if entry.win else ''})")
        summary["entries"].append(run_entry(entry, items, out, seed=seed, log=log, frame=frame))
        summary["pending"].remove(entry.name)
        _write(out, summary)
    return summary


def _write(out: Path, summary: dict) -> None:
    (out / "suite.json").write_text(json.dumps(summary, indent=1))
    (out / "suite.md").write_text(format_suite(summary))


# ------------------------------------------------------------------------------------------------------- table

def _ci(p: dict | None, key: str) -> str:
    if not p:
        return ""
    lo, hi = p[key]["ci95"]
    return f"{p[key]['mean']:+.3f} [{lo:+.3f}, {hi:+.3f}]"


def suite_rows(summary: dict) -> tuple[list[str], list[list[str]]]:
    """The suite table's header and rows: one row per entry and method (shared by suite.md and the report)."""
    head = ["entry", "part", "win", "scenes", "method", "OCC", "INT", "DIST (m)",
            "OCC - force", "INT - force", "OCC - authors", "INT - authors"]
    rows = []
    for e in summary["entries"]:
        lead = [e["name"], e["part"], "yes" if e["win"] else "diagnostic", str(len(e["scenes"]))]
        for name, v in e["methods"].items():
            pr = e.get("paired", {}).get(name, {})
            rows.append(lead + [name, f"{v['OCC']:.3f}", f"{v['INT']:.3f}", f"{v['DIST_m']:+.2f}",
                                _ci(pr.get("force"), "OCC"), _ci(pr.get("force"), "INT"),
                                _ci(pr.get("authors"), "OCC"), _ci(pr.get("authors"), "INT")])
        for name, why in e["not_applicable"].items():
            rows.append(lead + [name, "n/a: " + " ".join(why.split()), "", "", "", "", "", ""])
    for name in summary.get("pending", []):
        rows.append([name, "", "", "", "", "not run (still to come, or the run stopped before it)", "", "", "", "", "", ""])
    return head, rows


def win_tally(summary: dict) -> list[str]:
    """Per method and rival: on how many finished win entries both OCC and INT are below the rival's."""
    wins = [e for e in summary["entries"] if e["win"] and e["methods"]]
    lines = []
    for m in dict.fromkeys(name for e in wins for name in e["methods"]):
        for rival in RIVALS:
            pairs = [e["paired"].get(m, {}).get(rival) for e in wins]
            pairs = [p for p in pairs if p]
            if not pairs or m == rival:
                continue
            below = sum(p["OCC"]["mean"] < 0 and p["INT"]["mean"] < 0 for p in pairs)
            clear = sum(p["OCC"]["ci95"][1] < 0 and p["INT"]["ci95"][1] < 0 for p in pairs)
            lines.append(f"- {m} vs {rival}: OCC and INT both lower on {below} of {len(pairs)} win entries "
                         f"(both intervals below 0 on {clear})")
    return lines


def format_suite(summary: dict) -> str:
    """``suite.md``: the per-entry table, then the win tally."""
    head, rows = suite_rows(summary)
    lines = [f"# rllabel suite {summary['suite']} ({summary['part']} part)", "",
             f"Methods {', '.join(summary['methods'])}; `rl` is policies/nba.pt on court entries and policies/stu.pt "
             "on campus entries unless rl=CKPT is given. OCC and INT are frame-weighted over the entry's scenes, DIST "
             "label-weighted (as in Table 2). 'OCC - force' etc.: the mean over scenes of the per-scene difference "
             "and its paired 95 % Student-t interval over scenes (negative: fewer than the rival), for the entries "
             "in the win condition; 'diagnostic' entries are reported beside it.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    tally = win_tally(summary)
    if tally:
        lines += ["", "Win entries:", ""] + tally
    return "\n".join(lines) + "\n"
