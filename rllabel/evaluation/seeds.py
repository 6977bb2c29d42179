"""The mean of a recipe's seeds against the rivals, scene by scene.

Why: one seed of a PPO recipe says little about the recipe (the shipped recipes' seeds differ by more than the
gaps between methods), so a recipe is judged by the mean of its seeds. Each seed is scored by its own
``rllabel eval`` run (an eval folder, or a suite folder of such folders), usually beside ``force`` and the
authors' policy. This module pairs them: per scene, the mean over seeds of OCC and INT minus each rival's, with
the same paired Student-t interval over scenes as the suite table. The rivals are deterministic, so every folder
that scores a rival must give it the same per-scene numbers; if they differ the folders were not run on the same
scenes and settings, and pairing them would be wrong, so that is an error.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rllabel.errors import RLLabelError
from rllabel.evaluation.suite import RIVALS, _per_scene, paired

HEADLINE = ("OCC", "INT", "DIST_m")
PAIRED = ("OCC", "INT", "DIST_m")  # DIST is paired too: the win condition asks for less DIST than the authors' policy


@dataclass(frozen=True)
class Seed:
    """One seed's scores: ``folder`` (an eval or suite folder) and the method name it was scored under."""

    folder: Path
    method: str

    @classmethod
    def parse(cls, spec: str) -> "Seed":
        """``FOLDER:METHOD`` (the method name given to ``rllabel eval``, e.g. ``mix`` for ``mix=rl:CKPT``)."""
        folder, sep, method = spec.rpartition(":")
        if not sep or not folder or not method:
            raise RLLabelError(f"seed {spec!r}: expected FOLDER:METHOD, e.g. results/run-seed0:mix")
        return cls(Path(folder), method)


def entries_of(folder: Path) -> dict[str, Path]:
    """{entry name: eval folder}: a suite folder's entries, or the folder itself (named by its dataset)."""
    if (folder / "per_scene.csv").is_file():
        return {"": folder}
    found = {p.parent.name: p.parent for p in sorted(folder.glob("*/per_scene.csv"))}
    if not found:
        raise RLLabelError(f"{folder}: no per_scene.csv in it or in its sub-folders (not an rllabel eval or suite folder)")
    return found


def _metrics(folder: Path) -> dict:
    try:
        return json.loads((folder / "metrics.json").read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise RLLabelError(f"{folder}/metrics.json unreadable: {err}") from err


def _headline(folder: Path, method: str) -> dict:
    metrics = _metrics(folder)
    if method not in metrics.get("methods", {}):
        raise RLLabelError(f"{folder}: no method {method!r} in metrics.json (has {', '.join(metrics.get('methods', {}))})")
    return {k: float(metrics["methods"][method][k]) for k in HEADLINE}


def _same_rival(name: str, a: dict, b: dict, where: str) -> None:
    if set(a) != set(b) or any(abs(a[s][k] - b[s][k]) > 1e-9 for s in a for k in ("OCC", "INT")):
        raise RLLabelError(f"{where}: {name} scores differently across the seeds' folders, so they were not run on "
                           "the same scenes and settings; re-run them with one command each")


def seed_mean_entry(seeds: list[Seed], entry: str, label: str = "mean") -> dict:
    """One entry: every seed's headline, their mean, and the seed mean minus each rival (paired over scenes)."""
    per: dict = {}
    headlines, rivals, datasets = [], {}, set()
    for seed in seeds:
        folder = entries_of(seed.folder).get(entry)
        if folder is None:
            raise RLLabelError(f"{seed.folder}: no entry {entry!r}")
        datasets.add(str(_metrics(folder).get("dataset")))
        if len(datasets) > 1:
            raise RLLabelError(f"{entry or 'eval'}: the seeds' folders score different data sets ({', '.join(sorted(datasets))})")
        scores = _per_scene(folder / "per_scene.csv")
        if seed.method not in scores:
            raise RLLabelError(f"{folder}: no method {seed.method!r} in per_scene.csv")
        per[f"{seed.folder}:{seed.method}"] = scores[seed.method]
        headlines.append(_headline(folder, seed.method))
        for rival in RIVALS:
            if rival in scores:
                if rival in rivals:
                    _same_rival(rival, rivals[rival][0], scores[rival], entry or str(folder))
                else:
                    rivals[rival] = (scores[rival], _headline(folder, rival))
    scene_sets = [set(v) for v in per.values()] + [set(v[0]) for v in rivals.values()]
    if any(s != scene_sets[0] for s in scene_sets):
        raise RLLabelError(f"{entry or 'eval'}: the seeds and rivals were scored on different scenes")
    scenes = sorted(scene_sets[0])
    table = {label: {s: {k: float(np.mean([v[s][k] for v in per.values()])) for k in PAIRED} for s in scenes}}
    table.update({r: v[0] for r, v in rivals.items()})
    return {"seeds": len(seeds), "scenes": len(scenes),
            "each": headlines, "mean": {k: float(np.mean([h[k] for h in headlines])) for k in HEADLINE},
            "rivals": {r: v[1] for r, v in rivals.items()},
            "paired": {r: paired(table, label, r, keys=PAIRED) for r in rivals}}


def seed_mean(seeds: list[Seed], entries: list[str] | None = None) -> dict:
    """Every entry all seeds' folders share (or ``entries``): {entry: :func:`seed_mean_entry`}."""
    if not seeds:  # one seed is that method's own paired comparison with the rivals
        raise RLLabelError("no seeds given (FOLDER:METHOD ...)")
    shared = set.intersection(*(set(entries_of(s.folder)) for s in seeds))
    if not shared:
        raise RLLabelError("the seeds' folders share no entry (an eval folder pairs only with eval folders of the "
                           "same scenes, a suite folder with suite folders)")
    chosen = entries if entries else sorted(shared)
    missing = [e for e in chosen if e not in shared]
    if missing:
        raise RLLabelError(f"entries {', '.join(missing)} are not in every seed's folder")
    return {e: seed_mean_entry(seeds, e) for e in chosen}


def format_seed_mean(result: dict, seeds: list[Seed]) -> str:
    """A Markdown table: per entry the seeds, their mean, the rivals, and the mean minus each rival."""
    from rllabel.evaluation.suite import _ci

    lines = ["Seeds: " + ", ".join(f"`{s.folder}:{s.method}`" for s in seeds), "",
             "| entry | scenes | seeds OCC / INT / DIST | mean | " + " | ".join(
                 f"{r} | mean OCC - {r} | mean INT - {r} | mean DIST - {r} (m)" for r in RIVALS) + " |",
             "|" + "---|" * (4 + 4 * len(RIVALS))]
    for name, e in result.items():
        fmt = lambda h: f"{h['OCC']:.3f} / {h['INT']:.3f} / {h['DIST_m']:+.2f}"  # noqa: E731
        cells = [name or "(eval)", str(e["scenes"]), "; ".join(fmt(h) for h in e["each"]), fmt(e["mean"])]
        for r in RIVALS:
            p = e["paired"].get(r)
            cells += ([fmt(e["rivals"][r]), _ci(p, "OCC"), _ci(p, "INT"), _ci(p, "DIST_m")] if p
                      else ["not scored", "", "", ""])
        lines.append("| " + " | ".join(cells) + " |")
    wins = {r: sum(1 for e in result.values() if r in e["paired"] and e["paired"][r]["OCC"]["mean"] < 0
                   and e["paired"][r]["INT"]["mean"] < 0) for r in RIVALS}
    lines += ["", "; ".join(f"mean below {r} on OCC and INT on {n} of "
                            f"{sum(1 for e in result.values() if r in e['paired'])} entries" for r, n in wins.items())]
    return "\n".join(lines) + "\n"
