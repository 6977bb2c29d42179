"""Named data sets and their fixed splits: the one entry point the rest of rllabel uses.

``load_dataset("nba" | "stu" | "synthetic-court" | "synthetic-campus" | PATH)`` returns a :class:`Dataset` of 15 s
scenes (376 frames at 25 Hz) with train / val / test splits:

* ``nba``: the paper's 26 scenes (``nba/rl_label_processed/nba_full_split.csv`` under :func:`data_root`), splits
  test = the authors' test scenes, validation and train fixed in this module.
* ``stu``: the 26 rebuilt STU scenes (see :mod:`rllabel.data.scenes`), test = the authors' STU test scene numbers.
* ``synthetic-court`` / ``synthetic-campus``: the built-in scenes of :mod:`rllabel.data.synthetic`.
* PATH: any file or folder in a format rllabel reads, detected from its name and content (see
  :func:`load_path`), cut into 15 s scenes, with a deterministic ~60/15/25 split.

When ``nba`` or ``stu`` is asked for but the data is not there, the synthetic court / campus set comes back instead,
with ``synthetic=True`` and a ``notice`` saying so and where the public data lives: tests, demos and benchmarks keep
working on a machine without the data, and nobody mistakes synthetic results for the paper's.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from rllabel.data import nba, scenes, synthetic, ucy
from rllabel.data._textio import parse_rows, read_text
from rllabel.data.paths import PUBLIC_DATA_HINT, data_root
from rllabel.data.trajectories import Trajectories, check_motion
from rllabel.errors import DataError

KINDS = ("court", "campus")
SPLIT_NAMES = ("train", "val", "test")

NBA_TEST = (0, 13, 15, 16, 21, 22)
"""The RL-Label authors' NBA test scenes (``NBAPlayerGroup.LoadTasks``)."""
NBA_VAL = (5, 10, 18, 24)
"""rllabel's fixed NBA validation scenes: 4 of the 20 non-test scenes, spread over both line-ups."""
STU_TEST = (4, 8, 10, 12, 16, 25)
"""The authors' STU test scene numbers, applied to rllabel's chronological numbering."""
STU_VAL = (1, 7, 14, 20)
"""rllabel's fixed STU validation scenes: 4 of the 20 non-test scenes, from both recordings."""

NBA_FILE = ("nba", "rl_label_processed", "nba_full_split.csv")
STU_FOLDER = ("ucy", "original_vsp")


@dataclass
class Dataset:
    """A list of 15 s scenes with its splits.

    Scenes of real data sets are cached and shared between calls, so their arrays are read-only: copy before
    modifying (``traj.positions.copy()``); an in-place write raises instead of silently changing every later load.
    """

    name: str
    """``nba``, ``stu``, ``synthetic-court``, ``synthetic-campus`` or the file/folder name of a PATH."""
    kind: str
    """``court`` (NBA-like: 10 fast players) or ``campus`` (pedestrians entering and leaving)."""
    scenes: list[Trajectories]
    """Scene k is ``scenes[k]``; the split lists index into it."""
    splits: dict[str, list[int]]
    """``{"train": [...], "val": [...], "test": [...]}``: disjoint and together covering every scene."""
    synthetic: bool = False
    """True when the scenes are generated, not recorded (also when real data was asked for but not found)."""
    notice: str = ""
    """A message to show the user (why synthetic scenes are used and where the public data lives), or ''."""
    source: str = ""
    """Where the scenes came from (file or folder), for metadata."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise DataError(f"dataset {self.name}: kind must be one of {KINDS}, got {self.kind!r}")
        if set(self.splits) != set(SPLIT_NAMES):
            raise DataError(f"dataset {self.name}: splits must have keys {SPLIT_NAMES}, got {sorted(self.splits)}")
        every = sorted(i for idx in self.splits.values() for i in idx)
        if every != list(range(len(self.scenes))):
            raise DataError(f"dataset {self.name}: splits must be disjoint and cover scenes 0-{len(self.scenes) - 1}")

    def split(self, name: str) -> list[Trajectories]:
        """The scenes of split ``name`` (``train``, ``val``, ``test``, or ``all``), in index order."""
        if name == "all":
            return list(self.scenes)
        if name not in self.splits:
            raise DataError(f"dataset {self.name}: unknown split {name!r}; use train, val, test or all")
        return [self.scenes[i] for i in self.splits[name]]


def fixed_splits(num_scenes: int, test: tuple[int, ...], val: tuple[int, ...]) -> dict[str, list[int]]:
    """Train = every scene that is neither in ``test`` nor in ``val``."""
    held = set(test) | set(val)
    return {"train": [i for i in range(num_scenes) if i not in held], "val": sorted(val), "test": sorted(test)}


def default_splits(num_scenes: int, seed: int = 0) -> dict[str, list[int]]:
    """A deterministic ~60/15/25 train/val/test split of ``num_scenes`` scenes (26 scenes: 16/4/6, like NBA/STU).

    Scenes are shuffled with a fixed seed so that the held-out scenes are spread over the recording rather than all
    at its end. Small sets keep at least one training scene; val and test get one each from 3 and 4 scenes on.
    """
    order = np.random.default_rng(seed).permutation(num_scenes).tolist()
    n_test = int(round(0.25 * num_scenes)) if num_scenes >= 4 else (1 if num_scenes == 3 else 0)
    n_val = max(1, int(round(0.15 * num_scenes))) if num_scenes >= 4 else 0
    test, val = order[:n_test], order[n_test : n_test + n_val]
    return {"train": sorted(order[n_test + n_val :]), "val": sorted(val), "test": sorted(test)}


def _freeze(scene: Trajectories) -> Trajectories:
    scene.positions.flags.writeable = False
    scene.present.flags.writeable = False
    return scene


def _fresh(ds: Dataset) -> Dataset:
    """A shallow copy whose lists belong to the caller, so appending or re-splitting never touches the cache."""
    return replace(ds, scenes=list(ds.scenes), splits={k: list(v) for k, v in ds.splits.items()})


# ------------------------------------------------------------------------------------------------- named data sets

@functools.lru_cache(maxsize=8)
def _nba(path: str, stamp: tuple) -> Dataset:
    sc = [_freeze(check_motion(s, "court")) for s in nba.load_nba_scenes_csv(path)]
    if len(sc) != 26:
        raise DataError(f"{path}: expected the paper's 26 NBA scenes, found {len(sc)}")
    return Dataset("nba", "court", sc, fixed_splits(len(sc), NBA_TEST, NBA_VAL), source=path)


@functools.lru_cache(maxsize=8)
def _stu(folder: str, stamp: tuple) -> Dataset:
    sc = [_freeze(check_motion(s)) for s in scenes.stu_scenes(folder)]
    return Dataset("stu", "campus", sc, fixed_splits(len(sc), STU_TEST, STU_VAL), source=folder)


@functools.lru_cache(maxsize=4)
def _synthetic(kind: str) -> Dataset:
    sc = synthetic.synthetic_court() if kind == "court" else synthetic.synthetic_campus()
    sc = [_freeze(s) for s in sc]
    return Dataset(f"synthetic-{kind}", kind, sc, default_splits(len(sc)), synthetic=True,
                   source=f"rllabel.data.synthetic.synthetic_{kind}()")


def _stamp(paths: list[Path]) -> tuple:
    """Cache key part that changes when a file is edited, so a cached dataset never goes stale."""
    out = []
    for p in paths:
        st = p.stat()
        out.append((str(p), st.st_mtime_ns, st.st_size))
    return tuple(out)


def _fallback(kind: str, asked: str, why: str) -> Dataset:
    ds = _fresh(_synthetic(kind))
    ds.notice = (f"Using the built-in synthetic {kind} scenes instead of '{asked}': {why}. Results on them are not "
                 f"comparable with the paper's. {PUBLIC_DATA_HINT}")
    return ds


def load_dataset(spec: str) -> Dataset:
    """Load a data set by name (``nba``, ``stu``, ``synthetic-court``, ``synthetic-campus``) or by path.

    Real data sets are parsed once per process and cached (keyed on the files' modification times); each call
    returns a fresh :class:`Dataset` whose lists may be changed freely, but whose scene arrays are shared and
    read-only.

    Raises:
        DataError: PATH does not exist or cannot be read as any known format, or yields no 15 s scene;
            ``RLLABEL_DATA`` is set to something that is not a folder.
    """
    key = str(spec).strip()
    if not key:
        raise DataError("no dataset given: use nba, stu, synthetic-court, synthetic-campus or a path")
    low = key.lower()
    if low in ("synthetic-court", "synthetic-campus"):
        return _fresh(_synthetic(low.split("-", 1)[1]))
    if low in ("nba", "stu"):
        root = data_root()
        kind = "court" if low == "nba" else "campus"
        if root is None:
            return _fallback(kind, low, "no data folder was found (RLLABEL_DATA is not set and ../shared/data does "
                                        "not exist)")
        if low == "nba":
            path = root.joinpath(*NBA_FILE)
            if not path.is_file():
                return _fallback(kind, low, f"{path} does not exist")
            return _fresh(_nba(str(path), _stamp([path])))
        folder = root.joinpath(*STU_FOLDER)
        files = [folder / f"{n}.vsp" for n in (*scenes.STU_RECORDINGS, scenes.STU_EXTRA_RECORDING)]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            return _fallback(kind, low, f"{', '.join(missing)} not found")
        return _fresh(_stu(str(folder), _stamp(files)))
    path = Path(key).expanduser()
    if not path.exists():
        raise DataError(f"{key}: no such file or folder (and not a dataset name: nba, stu, synthetic-court, "
                        "synthetic-campus)")
    files = sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]
    return _fresh(_path_dataset(str(path.resolve()), _stamp([path, *files])))


# ----------------------------------------------------------------------------------------------------------- paths

def detect_format(path: str | Path) -> str:
    """Name the format of a file or folder: ``sportvu_player_csvs``, ``sportvu_json``, ``vsp``, ``ethucy``,
    ``nba_scenes_csv`` or ``rl_label_students``.

    Folders are recognised by the files they hold (per-player CSVs first, then ``.vsp``, ``.json``/``.7z``,
    ``.txt``, other ``.csv``); files by their extension, and ``.csv`` files by their content: a header with
    ``x_loc`` is a per-player SportVU file; a headerless 4-column file whose players all have equal row counts
    within each scene is a scene file like ``nba_full_split.csv``; any other is a ``student_all.csv``-like file
    of start time, person, x, y. File names are never consulted.

    Raises:
        DataError: Nothing recognisable.
    """
    path = Path(path)
    if path.is_dir():
        names = [p.name for p in path.iterdir() if p.is_file()]
        for fmt, test in (
            ("sportvu_player_csvs", lambda n: n.startswith(("pos_data_", "clean_pos_data_")) and n.endswith(".csv")),
            ("vsp", lambda n: n.lower().endswith(".vsp")),
            ("sportvu_json", lambda n: n.lower().endswith((".json", ".7z"))),
            ("ethucy", lambda n: n.lower().endswith(".txt")),
            ("csv", lambda n: n.lower().endswith(".csv")),
        ):
            if any(test(n) for n in names):
                return fmt
        raise DataError(f"{path}: no trajectory files in a format rllabel reads (.vsp, .txt, .csv, .json, .7z)")
    suffix = path.suffix.lower()
    if suffix in (".json", ".7z"):
        return "sportvu_json"
    if suffix == ".vsp":
        return "vsp"
    if suffix == ".txt":
        return "ethucy"
    if suffix == ".csv":
        text = read_text(path)
        first = next((line for line in text.splitlines() if line.strip()), "")
        if "x_loc" in first:
            return "sportvu_player_csvs"
        table = parse_rows(path, text.splitlines(), ("c0", "c1", "x", "y"))
        return "nba_scenes_csv" if _looks_like_scene_file(table) else "rl_label_students"
    raise DataError(f"{path}: unknown trajectory format {suffix or '(no extension)'!r}; rllabel reads .vsp, .txt "
                    "(ETH/UCY), .csv (SportVU per-player, nba_full_split, student_all), .json and .7z (SportVU)")


def _looks_like_scene_file(table: np.ndarray) -> bool:
    """A table of (scene, player, x, y) rows like ``nba_full_split.csv``, judged by its content alone.

    In a scene file both index columns are whole numbers and every player of a scene has the same number of
    rows (the recording's frames); in a students file (start time, person, x, y) people are tracked for
    different lengths. A scene with a single player cannot tell the two apart and is read as a scene file
    only if its first column is a whole number.
    """
    c0, c1 = table[:, 0], table[:, 1]
    if not (np.allclose(c0, np.round(c0)) and np.allclose(c1, np.round(c1))):
        return False
    cut = np.flatnonzero((np.diff(c1) != 0) | (np.diff(c0) != 0)) + 1
    starts = np.concatenate([[0], cut])
    lengths = np.diff(np.concatenate([starts, [len(c0)]]))
    scene_of_run = c0[starts]
    for s in np.unique(scene_of_run):
        runs = lengths[scene_of_run == s]
        if len(runs) > 1 and len(np.unique(runs)) > 1:
            return False
    return True


def load_path(path: str | Path) -> tuple[str, list[Trajectories]]:
    """Read a file or folder in any supported format and cut it into 15 s scenes; return ``(kind, scenes)``.

    Kind is ``court`` for SportVU data (per-player CSVs, raw JSON logs, NBA scene files) and ``campus`` otherwise.
    Court recordings are cut with the NBA rules (no stoppage, teleport or line-up change; greedy earliest
    windows); campus recordings are tiled into back-to-back windows from their first frame, resampled to 25 Hz
    first if needed (ETH/UCY files are 2.5 Hz). No track filter is applied to a PATH: that is a choice made only
    for the paper's STU rebuild. Scenes of an NBA scene file are kept as they are when they have 376 rows and
    tiled otherwise.

    Raises:
        DataError: Unreadable or unrecognised input, or not a single 15 s window in it.
    """
    path = Path(path)
    fmt = detect_format(path)
    files = sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]
    if path.is_dir() and fmt == "sportvu_player_csvs":
        prefix = "pos_data_" if any(p.name.startswith("pos_data_") for p in files) else "clean_pos_data_"
        return "court", [check_motion(s, "court") for s in _nonempty(path, scenes.court_scenes(
            nba.load_sportvu_player_csvs(path, prefix=prefix)))]
    if fmt == "sportvu_player_csvs":  # a single per-player file
        prefix = "clean_pos_data_" if path.name.startswith("clean_pos_data_") else "pos_data_"
        rec = nba._player_files_to_trajectories([path], prefix=prefix, source=str(path))
        return "court", [check_motion(s, "court") for s in _nonempty(path, scenes.court_scenes(rec))]
    out: list[Trajectories] = []
    kind = "campus"
    for f in files:
        if path.is_dir() and not _has_format(f, fmt):
            continue  # e.g. a PROVENANCE.md next to the data
        ffmt = detect_format(f) if fmt == "csv" else fmt
        if ffmt == "sportvu_json":
            kind = "court"
            out.extend(sc for run in nba.load_sportvu_json(f) for sc in scenes.court_scenes(run))
        elif ffmt == "vsp":
            out.extend(scenes.tile_windows(ucy.load_vsp(f)))
        elif ffmt == "ethucy":
            out.extend(scenes.tile_windows(ucy.load_ethucy_txt(f)))
        elif ffmt == "rl_label_students":
            out.extend(scenes.tile_windows(ucy.load_rl_label_students_csv(f)))
        elif ffmt == "nba_scenes_csv":
            kind = "court"
            for sc in nba.load_nba_scenes_csv(f):
                out.extend([sc] if sc.num_frames == scenes.SCENE_FRAMES else scenes.tile_windows(sc))
        elif ffmt == "sportvu_player_csvs":
            continue  # a per-player file among other CSVs: only meaningful as a whole folder
    return kind, [check_motion(s, kind) for s in _nonempty(path, out)]


def _has_format(f: Path, fmt: str) -> bool:
    suffix = f.suffix.lower()
    return {"vsp": suffix == ".vsp", "sportvu_json": suffix in (".json", ".7z"), "ethucy": suffix == ".txt",
            "csv": suffix == ".csv"}.get(fmt, True)


def _nonempty(path: Path, sc: list[Trajectories]) -> list[Trajectories]:
    if not sc:
        raise DataError(f"{path}: holds no usable 15 s scene ({scenes.SCENE_FRAMES} frames at 25 Hz with objects, "
                        "and for court data no stoppage, teleport or line-up change inside)")
    return sc


@functools.lru_cache(maxsize=16)
def _path_dataset(path: str, stamp: tuple) -> Dataset:
    kind, sc = load_path(path)
    sc = [_freeze(s) for s in sc]
    return Dataset(Path(path).name, kind, sc, default_splits(len(sc)), source=path)
