"""``rllabel eval``: run placement methods on a data set's scenes and write the paper's Table 2 and more.

Output folder layout: ``metrics.json``, ``per_scene.csv``, ``table.md`` and
``rollouts/<method>/<scene>.npz``. Everything is deterministic: methods are deterministic, the viewpoint is
the authors' fixed camera unless the config says otherwise, and seeds are fixed.
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import json
import os
import platform
import re
import secrets
import shutil
import subprocess
import tempfile
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from rllabel._util import plain
from rllabel.envs import config_for, split_indices
from rllabel.envs.config import with_observation_frame
from rllabel.envs.factory import make_world
from rllabel.errors import RLLabelError
from rllabel.evaluation.rollout import Recording, record
from rllabel.geometry.camera import Camera
from rllabel.geometry.metrics import METRICS, pool, scene_metrics
from rllabel.profiles import NBA, profile

PAPER_TABLE2 = {
    "nba": {"no": (0.15, 0.0, 0.0), "force": (0.05, 0.04, 11.29), "rl": (0.04, 0.02, 7.34)},
    "stu": {"no": (0.18, 0.0, 0.0), "force": (0.07, 0.06, 11.46), "rl": (0.06, 0.02, 2.58)},
}
"""The paper's Table 2 (OCC, INT, DIST m): 'force' is its plane Hedgehog Force baseline."""
CALIBRATION_NBA = {"no": (0.255, 0.0, 0.0), "force-published": (0.048, 0.156, 11.4)}
"""The authors' geometry and Force baseline re-run on the NBA test scenes."""
BUILTIN_METHODS = ("no", "force-published", "force")
EXTRA_METHODS: dict = {}
"""Methods that packages outside the core add by name (``register_method``): rllabel's experiments register
the look-ahead planners here when ``rllabel.experiments.register`` is imported (the CLI does)."""
CHECKPOINT_METHODS: set = set()
"""The registered methods that act with a trained policy file, named like ``rl``: ``KIND=CKPT`` or
``NAME=KIND:CKPT`` (the look-ahead planner over a learned policy, ``lookahead-rl``)."""


def register_method(name: str, factory, checkpoint: bool = False) -> None:
    """Make ``name`` a method of ``--methods``: ``factory(config, profile, dataset_name)`` returns its policy;
    with ``checkpoint`` the method takes a policy file (``name=CKPT``) and the factory gets it as a fourth argument."""
    if name in BUILTIN_METHODS or name in ("authors", "rl"):
        raise RLLabelError(f"method {name!r} is built in and cannot be replaced")
    EXTRA_METHODS[name] = factory
    CHECKPOINT_METHODS.discard(name)
    if checkpoint:
        CHECKPOINT_METHODS.add(name)


def takes_checkpoint(kind: str) -> bool:
    """Whether a method kind acts with a trained rllabel policy file (``rl`` and the registered ones)."""
    return kind == "rl" or kind in CHECKPOINT_METHODS


def parse_methods(spec: str) -> list[tuple[str, str, str | None]]:
    """'no,force,rl=CKPT,best=rl:CKPT' -> [(name, kind, checkpoint)]."""
    out = []
    for item in [s.strip() for s in spec.split(",") if s.strip()]:
        named = _checkpoint_method(item)
        if named:
            out.append(named)
        elif item in CHECKPOINT_METHODS:
            raise RLLabelError(f"method {item!r} acts with a trained policy: {item}=CKPT or NAME={item}:CKPT")
        elif item in BUILTIN_METHODS or item in EXTRA_METHODS:
            out.append((item, item, None))
        elif item == "authors":
            out.append(("authors", "authors", None))
        elif item.startswith("authors="):
            out.append(("authors", "authors", item[len("authors="):]))
        elif "=authors:" in item:
            name, path = item.split("=authors:", 1)
            out.append((name, "authors", path))
        elif item.startswith("rl="):
            out.append(("rl", "rl", item[3:]))
        elif "=rl:" in item:
            name, ckpt = item.split("=rl:", 1)
            out.append((name, "rl", ckpt))
        else:
            extra = "".join(f"{m}, " for m in EXTRA_METHODS)
            hint = ("" if EXTRA_METHODS else
                    " (the look-ahead planners are experiments: import rllabel.experiments.register)")
            raise RLLabelError(f"unknown method {item!r}; expected {', '.join(BUILTIN_METHODS)}, {extra}authors, "
                               f"authors=FILE.onnx, NAME=authors:FILE.onnx, rl=CKPT or NAME=rl:CKPT{hint}")
    names = [n for n, _, _ in out]
    if len(set(names)) != len(names):
        raise RLLabelError(f"method names must be unique, got {names}")
    for name, kind, path in out:  # a name becomes the folder rollouts/<name>/, so it must stay inside --out
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.+-]*", name):
            raise RLLabelError(f"method name {name!r} cannot name a rollouts/ folder: use letters, digits and "
                               "'_', '-', '.', '+' (not starting with a symbol)")
        if takes_checkpoint(kind) and not path.strip():
            raise RLLabelError(f"method {name!r} names no checkpoint file ({kind}=CKPT or NAME={kind}:CKPT)")
    if not out:
        raise RLLabelError("no methods given")
    return out


def _checkpoint_method(item: str) -> tuple[str, str, str] | None:
    """``KIND=CKPT`` or ``NAME=KIND:CKPT`` for a registered checkpoint-taking KIND, else None."""
    for kind in sorted(CHECKPOINT_METHODS, key=len, reverse=True):  # the longest kind first: a-b before a
        if item.startswith(kind + "="):
            return kind, kind, item[len(kind) + 1:]
        if f"={kind}:" in item:
            name, path = item.split(f"={kind}:", 1)
            return name, kind, path
    return None


def make_policy(kind: str, config, dataset, checkpoint: str | None = None, scenes=None):
    """A placement policy by name (the force baseline with its committed tuned weights).

    ``dataset`` is the loaded data set (or its name): its profile picks the force weights and defaults.
    ``checkpoint`` is the file of a learned method (``rl``: an rllabel checkpoint; ``authors``: an ONNX
    file, None for the data set's default); ``scenes`` are the data set's scenes, from which the authors'
    observation takes its speed scale.
    """
    prof = profile(dataset, default=NBA)
    dataset_name = getattr(dataset, "name", str(dataset))
    if kind == "no":
        from rllabel.baselines.no_management import NoManagement

        return NoManagement()
    if kind == "force-published":
        from rllabel.baselines.force_published import ForcePublished

        return ForcePublished(config.layout)
    if kind == "force":
        from rllabel.baselines.force import TUNED, ForceBaseline

        return ForceBaseline(config, TUNED[prof.key])
    if kind in CHECKPOINT_METHODS:
        return EXTRA_METHODS[kind](config, prof, dataset_name, checkpoint)
    if kind in EXTRA_METHODS:
        return EXTRA_METHODS[kind](config, prof, dataset_name)
    if kind == "authors":
        from rllabel.models.authors import AuthorsPolicy, resolve_model

        return AuthorsPolicy(resolve_model(checkpoint, prof.key), config, scenes or [])
    if kind == "rl":
        from rllabel.models.policy import load_policy

        return load_policy(checkpoint, config, dataset=dataset_name)
    raise RLLabelError(f"unknown method {kind!r}")


def git_revision() -> str:
    try:
        from rllabel.resources import repo_root

        root = repo_root()
        if root is None:  # an installed wheel: no checkout to ask
            return "unknown"
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True, timeout=5)
        return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "") if rev.returncode == 0 else "unknown"
    except Exception:
        return "unknown"


def versions() -> dict:
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for pkg in ("rllabel", "numpy", "mujoco", "torch", "torchrl", "tensordict"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def evaluate(dataset, split: str, methods: list[tuple[str, str, str | None]], out_dir: str | None = None,
             seed: int = 0, log=print, yaw: float = 0.0, config_overrides: dict | None = None,
             frame: str | None = None) -> dict:
    """Run every method on the split's scenes; returns the metrics.json content (and writes files).

    ``yaw`` turns the viewer's head by that many degrees (the authors' viewpoint is 0): how a placement
    survives a viewpoint it was not tuned or trained for. ``config_overrides`` sets other environment
    fields of every method's task the same way (e.g. ``pitch_range``, ``view_distance``: the unseen suite).
    ``frame`` ('view' or 'aim', ``ObservationConfig.frame``) is the camera rllabel's learned policies observe
    through (None: each policy's own); the baselines and the authors' policy read the viewer's screen either way.
    """
    ids = split_indices(dataset, split)
    if not ids:
        raise RLLabelError(f"split {split!r} of {dataset.name} has no scenes")
    overrides = {**(config_overrides or {}), **({"yaw_range": (float(yaw), float(yaw))} if yaw else {})}
    cfg = config_for(dataset, **overrides)
    if frame is not None:
        cfg = with_observation_frame(cfg, frame)
    out = Path(out_dir) if out_dir else None
    if out and out.exists() and not out.is_dir():
        raise RLLabelError(f"--out {out} is a file, not a folder")
    # Every method (checkpoints and ONNX files included) is loaded before anything is written, and the files
    # go to a temporary sibling folder that replaces the earlier evaluation only once all of them exist: a bad
    # checkpoint or an error in any scene's rollout leaves DIR exactly as it was.
    policies = [make_policy(kind, cfg, dataset, ckpt, dataset.scenes) for _, kind, ckpt in methods]
    result = {"dataset": dataset.name, "split": split, "scenes": ids, "methods": {}, "meta": {}}
    rows = []
    timings = {}
    with staged_out_dir(out) as stage:
        for (name, kind, ckpt), policy in zip(methods, policies):
            t0 = time.perf_counter()
            agg, per_rows, t_sim = run_method(dataset, ids, name, kind, policy, cfg, seed, stage)
            rows += per_rows
            if ckpt:
                agg["checkpoint"] = ckpt
            result["methods"][name] = agg
            timings[name] = {"simulate_s": t_sim, "total_s": time.perf_counter() - t0}
            log(f"{name}: OCC {agg['OCC']:.3f}  INT {agg['INT']:.3f}  DIST {agg['DIST_m']:+.2f} m  "
                f"({timings[name]['total_s']:.1f} s)")
        result["meta"] = {
            "git": git_revision(), "config": plain(asdict(cfg)), "seed": seed, "versions": versions(),
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), "timings": timings,
            "data": dataset.source if hasattr(dataset, "source") else "", "synthetic": bool(dataset.synthetic),
        }
        if stage:
            write_results(stage, result, rows)
    return result


def run_method(dataset, ids, name, kind, policy, cfg, seed, stage):
    """One method on the split's scenes: pooled metrics, per-scene rows, simulation seconds; rollouts go to
    ``stage/rollouts/<name>/`` when there is a stage."""
    t0 = time.perf_counter()
    method_cfg = replace(cfg, **getattr(policy, "env_overrides", {}))
    world = make_world([dataset.scenes[i] for i in ids], dataset.kind, method_cfg, seed=seed)
    rec = record(world, policy, keep_observations=(kind == "rl"))
    t_sim = time.perf_counter() - t0
    per, rows = [], []
    for k, scene_id in enumerate(ids):
        cam = Camera(rec.cam_pos[k:k + 1], rec.cam_rot[k:k + 1])
        t = int(rec.steps[k])
        m = scene_metrics(cam, rec.object_pos[k, :t], rec.present[k, :t], rec.offsets[k, :t],
                          rec.rel_vel[k, :t], cfg.layout, cfg.layout.physics_dt, grid=cfg.ray_grid)
        per.append(m)
        rows.append({"method": name, "scene": scene_id, **{key: m[key] for key in METRICS}})
        if stage:
            save_rollout(stage / "rollouts" / name / f"{scene_id}.npz", rec, k, dataset.scenes[scene_id], method_cfg)
    return pool(per), rows, t_sim


def write_results(folder: Path, result: dict, rows: list[dict]) -> None:
    """``metrics.json``, ``per_scene.csv`` and ``table.md`` of a finished evaluation."""
    with open(folder / "metrics.json", "w") as f:
        json.dump(result, f, indent=1)
    with open(folder / "per_scene.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["method", "scene", *METRICS])
        writer.writeheader()
        writer.writerows(rows)
    (folder / "table.md").write_text(format_table(result))


EVAL_FILES = ("metrics.json", "per_scene.csv", "table.md", "rollouts")
"""What an evaluation owns in its ``--out`` folder; anything else there is left alone."""


@contextlib.contextmanager
def staged_out_dir(out: Path | None):
    """A temporary sibling of ``out`` to write into; on success its files replace the earlier evaluation's,
    on any exception (or Ctrl-C) it is removed and ``out`` is left exactly as it was. None: no files."""
    if out is None:
        yield None
        return
    out = out.resolve() if out.exists() else out  # a linked folder is staged beside its target (same disk)
    made = [p for p in (out.parent, *out.parent.parents) if not p.exists()]
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        stage = out.parent / f".{out.name}.{secrets.token_hex(4)}.partial"
        stage.mkdir()  # not mkdtemp: its 0700 mode would become out's when a new out is renamed into place
    except OSError as err:
        raise RLLabelError(f"--out {out}: cannot write beside it ({err.strerror or err})") from None
    try:
        yield stage
        swap_in(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        for p in made:  # folders made for the stage alone (deepest first), when nothing was put in them
            if not out.exists():
                with contextlib.suppress(OSError):
                    p.rmdir()


def swap_in(stage: Path, out: Path) -> None:
    """Move a finished evaluation from ``stage`` into ``out``; the earlier one is put back if a move fails."""
    if not out.exists():
        os.replace(stage, out)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".earlier", dir=out.parent))
    moved_out, moved_in = [], []
    try:
        for name in EVAL_FILES:
            if os.path.lexists(out / name):
                os.replace(out / name, old / name)
                moved_out.append(name)
        for name in EVAL_FILES:
            if os.path.lexists(stage / name):
                os.replace(stage / name, out / name)
                moved_in.append(name)
    except OSError as err:
        for name in moved_in:
            os.replace(out / name, stage / name)
        for name in moved_out:
            os.replace(old / name, out / name)
        raise RLLabelError(f"--out {out}: cannot replace the earlier evaluation ({err.strerror or err}); it "
                           "was left as it was") from None
    finally:
        shutil.rmtree(old, ignore_errors=True)


def save_rollout(path: Path, rec: Recording, k: int, scene, cfg) -> None:
    """One scene's recording: per physics step objects, presence, labels (world) and offsets."""
    path.parent.mkdir(parents=True, exist_ok=True)
    t = int(rec.steps[k])
    lay = cfg.layout
    obj = rec.object_pos[k, :t]
    label_xy = obj + rec.offsets[k, :t]
    label_pos = np.concatenate([label_xy, np.full(label_xy.shape[:-1] + (1,), lay.label_height)], -1)
    data = {
        "dt": np.float64(lay.physics_dt), "object_pos": obj, "present": rec.present[k, :t],
        "label_pos": label_pos, "label_vel": np.gradient(label_xy, lay.physics_dt, axis=0) if t > 1 else np.zeros_like(label_xy),
        "offsets": rec.offsets[k, :t], "rel_vel": rec.rel_vel[k, :t], "occupant": rec.occupant[k, :t],
        "cam_pos": rec.cam_pos[k], "cam_rot": rec.cam_rot[k], "ids": np.array(scene.ids),
        "square_half": np.float64(lay.square_half), "panel_size": np.array([lay.panel_width, lay.panel_height]),
    }
    for key, arr in rec.observations.items():
        data[f"obs_{key}"] = arr[k]
    np.savez_compressed(path, **data)


def format_table(result: dict) -> str:
    """Table 2 layout for one data set, with the paper's rows and the calibration reference beside it."""
    name = result["dataset"]
    lines = [f"## {name} ({result['split']} scenes {result['scenes']})", "",
             "| method | OCC | INT | DIST (m) | DIST (%) | OCC_labels | OCC_objects | OCC_own | OCC_union |",
             "|---|---|---|---|---|---|---|---|---|"]
    for m, v in result["methods"].items():
        lines.append(f"| {m} | {v['OCC']:.3f} | {v['INT']:.3f} | {v['DIST_m']:+.2f} | {v['DIST_pct']:+.1f} | "
                     f"{v['OCC_labels']:.3f} | {v['OCC_objects']:.3f} | {v['OCC_own']:.3f} | "
                     f"{v.get('OCC_union', float('nan')):.3f} |")
    paper = PAPER_TABLE2.get(name)
    if paper:
        lines += ["", "Paper (Table 2): " + "; ".join(
            f"{k} OCC {o:.2f} INT {i:.2f} DIST {d:+.2f} m" for k, (o, i, d) in paper.items())]
    if name == "nba" and result["split"] == "test":
        lines += ["Calibration (authors' geometry and Force re-run, NBA test): " + "; ".join(
            f"{k} OCC {o:.3f} INT {i:.3f} DIST {d:+.1f} m" for k, (o, i, d) in CALIBRATION_NBA.items())]
    if "force-published" in result["methods"]:
        fp = result["methods"]["force-published"]
        lines += ["", "Ratios to force-published (paper RL/Force: NBA 0.8 / 0.5 / 0.65, STU 0.86 / 0.33 / 0.23):", "",
                  "| method | OCC | INT | DIST |", "|---|---|---|---|"]
        for m, v in result["methods"].items():
            r = lambda k: v[k] / fp[k] if fp[k] else float("nan")
            lines.append(f"| {m} | {r('OCC'):.2f} | {r('INT'):.2f} | {r('DIST_m'):.2f} |")
    lines += ["", "| method | occluded area | jitter (px/s²) | leader (px) | off-screen | readable |",
              "|---|---|---|---|---|---|"]
    for m, v in result["methods"].items():
        lines.append(f"| {m} | {v['occluded_area']:.3f} | {v['jitter']:.0f} | {v['leader_length']:.0f} | "
                     f"{v['offscreen']:.3f} | {v['readable']:.3f} |")
    lines += ["", "95 % confidence intervals over scenes (t): " + "; ".join(
        f"{m} OCC [{v['OCC_ci95'][0]:.3f}, {v['OCC_ci95'][1]:.3f}] INT [{v['INT_ci95'][0]:.3f}, {v['INT_ci95'][1]:.3f}] "
        f"DIST [{v['DIST_m_ci95'][0]:+.2f}, {v['DIST_m_ci95'][1]:+.2f}]" for m, v in result["methods"].items())]
    return "\n".join(lines) + "\n"
