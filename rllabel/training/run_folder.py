"""A training run's folder: the one place that writes and reads its files, and stops it cleanly on a signal.

A run folder holds ``config.json`` (the resolved configuration), ``recipe.toml`` (the recipe file it was started
from, when there was one), ``checkpoint.pt`` (the last update: weights, optimizer, step, random state),
``best.pt`` (the best-validating policy), ``progress.csv`` (one row per update), ``tb/`` (TensorBoard) and
``summary.json``. Every JSON and checkpoint file is written atomically (a temporary file, then a rename), so a
run killed at any moment leaves either the old file or the new one, never half of one; a torn last line of
``progress.csv`` (a kill in the middle of a write) is dropped when the run resumes.
"""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import sys
from pathlib import Path

from rllabel.errors import RLLabelError

CONFIG_FILE = "config.json"
RECIPE_FILE = "recipe.toml"
STATE_FILE = "checkpoint.pt"
BEST_FILE = "best.pt"
PROGRESS_FILE = "progress.csv"
SUMMARY_FILE = "summary.json"


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then rename it over ``path``."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_save(obj, path: Path) -> None:
    """``torch.save`` to a temporary file, then rename: a crash never leaves a half-written checkpoint."""
    import torch

    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def read_json_file(path: Path, what: str) -> dict:
    """A JSON object from ``path``, or one clear error naming the file (empty, truncated or not an object)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError) as err:
        raise RLLabelError(f"cannot read the {what} {path} ({err})") from None
    except json.JSONDecodeError as err:
        raise RLLabelError(f"the {what} {path} is empty or truncated ({err.msg} at line {err.lineno}); "
                           "start a new --out, or --force to replace the run") from None
    if not isinstance(data, dict):
        raise RLLabelError(f"the {what} {path} is not a JSON object")
    return data


class RunFolder:
    """Paths and file handling of one training run; what a run has saved decides what ``--resume`` does."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def file(self, name: str) -> Path:
        return self.path / name

    @property
    def checkpoint(self) -> Path:
        return self.path / STATE_FILE

    @property
    def best(self) -> Path:
        return self.path / BEST_FILE

    def has_checkpoint(self) -> bool:
        return self.checkpoint.is_file()

    def holds_run(self) -> bool:
        """Anything a run wrote: a new run must not silently replace it."""
        return any(self.file(f).exists() for f in (STATE_FILE, BEST_FILE, PROGRESS_FILE, CONFIG_FILE))

    def read_config(self) -> dict | None:
        """The run's recorded configuration (``None`` when it has none); a torn file is one clear error."""
        path = self.file(CONFIG_FILE)
        if not path.is_file():
            return None
        data = read_json_file(path, "run configuration")
        if not isinstance(data.get("train"), dict):
            raise RLLabelError(f"the run configuration {path} has no 'train' settings; start a new --out")
        return data

    def write_config(self, data: dict) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.file(CONFIG_FILE), json.dumps(data, indent=1))

    def read_recipe_text(self) -> str | None:
        path = self.file(RECIPE_FILE)
        return path.read_text() if path.is_file() else None

    def write_recipe_text(self, text: str) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.file(RECIPE_FILE), text)

    def write_summary(self, summary: dict) -> None:
        atomic_write_text(self.file(SUMMARY_FILE), json.dumps(summary, indent=1))

    def repair_progress(self) -> int:
        """Drop a torn last row of ``progress.csv`` (a kill during a write); returns the rows kept."""
        path = self.file(PROGRESS_FILE)
        if not path.is_file():
            return 0
        text = path.read_text()
        lines = text.splitlines(keepends=True)
        if not lines:
            return 0
        width = len(next(csv.reader(io.StringIO(lines[0]))))
        keep = [lines[0]]
        for line in lines[1:]:
            fields = next(csv.reader(io.StringIO(line)), [])
            if not line.endswith("\n") or len(fields) != width:
                break  # the torn row, and anything after it
            keep.append(line)
        if len(keep) != len(lines):
            atomic_write_text(path, "".join(keep))
        return len(keep) - 1

    def progress_rows(self) -> int:
        path = self.file(PROGRESS_FILE)
        if not path.is_file():
            return 0
        return max(len(path.read_text().splitlines()) - 1, 0)


class ProgressLog:
    """``progress.csv`` (one row per update) and TensorBoard scalars, appended to when a run resumes."""

    def __init__(self, folder: RunFolder, append: bool, tensorboard: bool = True):
        path = folder.file(PROGRESS_FILE)
        self.new = not (append and path.is_file() and path.stat().st_size > 0)
        self.header = None if self.new else next(csv.reader(io.StringIO(path.read_text().splitlines()[0])))
        self.file = open(path, "w" if self.new else "a", newline="")
        self.writer = None
        self.tb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self.tb = SummaryWriter(str(folder.file("tb")))
            except Exception:  # tensorboard missing: CSV only
                self.tb = None

    def write(self, row: dict, extra_fields: list[str], step: int) -> None:
        if self.writer is None:
            fields = self.header or list(row.keys()) + [k for k in extra_fields if k not in row]
            self.writer = csv.DictWriter(self.file, fieldnames=fields, extrasaction="ignore")
            if self.new:
                self.writer.writeheader()
        self.writer.writerow(row)
        self.file.flush()
        if self.tb is not None:
            for k, v in row.items():
                if isinstance(v, (int, float)) and k != "step":
                    self.tb.add_scalar(k, v, step)

    def close(self) -> None:
        self.file.close()
        if self.tb is not None:
            self.tb.close()


class Interrupts:
    """Ctrl-C and SIGTERM during training: say at once what happens, stop soon, a second one stops at once.

    During collection nothing is lost by stopping at once: the last update's checkpoint stands and the partial
    collection is dropped (``--resume`` continues from that checkpoint), so the signal is raised as
    ``KeyboardInterrupt`` into the collector. During an update or a validation the run finishes it (a few
    seconds), saves, and stops; a second signal stops at once.
    """

    def __init__(self, log=print):
        self.log = log
        self.requested = False
        self.collecting = False
        self._previous: dict = {}

    def __enter__(self) -> "Interrupts":
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.getsignal(sig)
            signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum, frame) -> None:
        name = "Ctrl-C" if signum == signal.SIGINT else "SIGTERM"
        if self.requested:
            print(f"rllabel: {name} again: stopping at once", file=sys.stderr, flush=True)
            raise KeyboardInterrupt
        self.requested = True
        if self.collecting:
            print(f"rllabel: {name}: stopping the collection now; the last checkpoint stands", file=sys.stderr,
                  flush=True)
            raise KeyboardInterrupt
        print(f"rllabel: {name}: finishing this update and saving a checkpoint (a few seconds); "
              f"{name} again stops at once", file=sys.stderr, flush=True)
