"""More training scenes from the same recordings: the mirror image, the recording played backwards, the
rest of the NBA quarter the paper's scenes were cut from, and the rest of the UCY recording STU scene 25 was
cut from.

Why: a data set has only 16 train scenes, and the learned policies peak early and then
drift, which looks like overfitting. Both transformations keep what a label sees physically plausible.
The viewer's camera sits on the court's (or campus') centre line (x = 0) looking along +y, so mirroring x
gives the view a viewer on the mirrored court would have; and people moving backwards still move like
people (same speeds, same crowding). Only the train split grows: the copies are appended as new scenes
and added to ``train``, so validation and test scenes and their indices are untouched.
"""

from __future__ import annotations

from dataclasses import replace
from itertools import combinations
from pathlib import Path

import numpy as np

from rllabel.data.registry import Dataset
from rllabel.data.trajectories import Trajectories, map_frame_meta
from rllabel.errors import DataError, RLLabelError

AUGMENTATIONS = ("mirror", "reverse")
EXTRA_TRAIN = ("nba-quarter", "stu-uni")
"""Sources of extra train scenes (``TrainConfig.extra_train``)."""


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only copy: augmented scenes follow the cached scenes' rule (``Dataset``: copy before modifying)."""
    a = np.array(a)
    a.flags.writeable = False
    return a


def mirrored(traj: Trajectories) -> Trajectories:
    """The scene reflected in the viewer's centre line: x -> -x."""
    pos = np.array(traj.positions)
    pos[..., 0] *= -1.0
    return replace(traj, positions=_frozen(pos), present=_frozen(traj.present), source=f"{traj.source} (mirrored)",
                   meta={**traj.meta, "mirrored": True})


def reversed_in_time(traj: Trajectories) -> Trajectories:
    """The scene played backwards (objects that left now enter, and the other way round); per-frame ``meta``
    arrays (the game clock) are reversed with it."""
    meta = map_frame_meta(traj.meta, traj.num_frames, lambda v: _frozen(v[::-1]))
    return replace(traj, positions=_frozen(traj.positions[::-1]), present=_frozen(traj.present[::-1]),
                   source=f"{traj.source} (reversed)", meta={**meta, "reversed": True})


_TRANSFORMS = {"mirror": mirrored, "reverse": reversed_in_time}


def augment_train_split(dataset: Dataset, kinds: tuple[str, ...]) -> Dataset:
    """``dataset`` with every non-empty combination of ``kinds`` applied to each train scene, appended to
    the scenes and to the train split (two kinds: 3 copies per scene, so 4x the train scenes)."""
    unknown = [k for k in kinds if k not in _TRANSFORMS]
    if unknown:
        raise RLLabelError(f"unknown augmentation {unknown[0]!r}; expected any of {', '.join(AUGMENTATIONS)}")
    kinds = tuple(dict.fromkeys(kinds))
    if not kinds:
        return dataset
    scenes = list(dataset.scenes)
    train = list(dataset.splits["train"])
    for r in range(1, len(kinds) + 1):
        for combo in combinations(kinds, r):
            for i in dataset.splits["train"]:
                traj = dataset.scenes[i]
                for kind in combo:
                    traj = _TRANSFORMS[kind](traj)
                traj = replace(traj, meta={**traj.meta, "augmented_from": i})
                train.append(len(scenes))
                scenes.append(traj)
    return replace(dataset, scenes=scenes, splits={**dataset.splits, "train": train})


def nba_quarter_scenes(folder=None) -> list[Trajectories]:
    """The 15 s windows of the CLE @ GSW first quarter that share no frame with any of the paper's 26 scenes.

    Why: the paper's scenes take 26 windows of the quarter (``nba.PAPER_SCENE_POS_DATA_ROWS``); the rest of it
    is recorded tracking of the same game that no split uses. The windows follow the paper's scene rules
    (``scenes.court_scenes``: no stoppage, teleport or line-up change inside) and keep only the players present
    in them (ten); they are in the paper scenes' frame (the two files agree exactly on the shared rows).
    """
    from rllabel.data import nba, scenes
    from rllabel.data.trajectories import check_motion

    if folder is None:
        folder = _in_data_folder("nba", "cle_at_gsw_2015-12-25_q1")
    if folder is None or not folder.is_dir():
        raise DataError("data.extra_train = \"nba-quarter\" needs the SportVU quarter nba/cle_at_gsw_2015-12-25_q1/ "
                        "(pos_data_*.csv) in the data folder (see 'rllabel data download')")
    rec = nba.load_sportvu_player_csvs(folder)
    breaks = scenes.court_breaks(rec)
    for start in nba.PAPER_SCENE_POS_DATA_ROWS:  # no window may share a frame with a paper scene
        breaks[max(0, start - 1):start + scenes.SCENE_FRAMES] = True
    out = []
    for s in scenes.greedy_windows(breaks):
        stop = s + scenes.SCENE_FRAMES
        window = scenes.slice_frames(rec, s, stop, source=f"{rec.source}[{s}:{stop}]")
        window = scenes.select_objects(window, window.present.any(0))
        window = replace(window, positions=_frozen(window.positions), present=_frozen(window.present),
                         meta={**window.meta, "pos_data_start_row": s, "extra_train": "nba-quarter"})
        out.append(check_motion(window, "court"))
    return out


def stu_uni_scenes() -> list[Trajectories]:
    """The 15 s windows of ``uni_examples`` that share no frame with STU scene 25
    (``scenes.stu_extra_recording_windows``): the only train scenes from scene 25's closer, faster camera."""
    from rllabel.data import scenes
    from rllabel.data.registry import STU_FOLDER

    folder = _in_data_folder(*STU_FOLDER)
    if folder is None or not (folder / f"{scenes.STU_EXTRA_RECORDING}.vsp").is_file():
        raise DataError(f"data.extra_train = \"stu-uni\" needs {'/'.join(STU_FOLDER)}/{scenes.STU_EXTRA_RECORDING}.vsp in the "
                        "data folder (see 'rllabel data download')")
    return scenes.stu_extra_recording_windows(folder)


def _in_data_folder(*parts: str) -> Path | None:
    """``parts`` under the public data folder (``paths.data_root``), or None where there is no data folder."""
    from rllabel.data.paths import data_root

    root = data_root()
    return None if root is None else root.joinpath(*parts)


_EXTRA_SOURCES = {"nba-quarter": ("nba", nba_quarter_scenes), "stu-uni": ("stu", stu_uni_scenes)}


def add_extra_train(dataset: Dataset, source: str) -> Dataset:
    """``dataset`` with ``source``'s scenes appended to the scenes and the train split ('' = unchanged)."""
    if not source:
        return dataset
    if source not in EXTRA_TRAIN:
        raise RLLabelError(f"unknown extra train scenes {source!r}; expected one of {', '.join(EXTRA_TRAIN)}")
    needs, make = _EXTRA_SOURCES[source]
    if dataset.name != needs or dataset.synthetic:
        raise RLLabelError(f"data.extra_train = {source!r} adds {needs.upper()} scenes; it needs the {needs} data set, "
                           f"not {dataset.name}")
    extra = make()
    first = len(dataset.scenes)
    train = list(dataset.splits["train"]) + list(range(first, first + len(extra)))
    return replace(dataset, scenes=list(dataset.scenes) + extra, splits={**dataset.splits, "train": train})


def training_scenes(dataset: Dataset, extra: str = "", augment: tuple[str, ...] = (), *, procedural: int = 0,
                    procedural_seed: int = 0, procedural_params=None) -> Dataset:
    """The scenes a training run sees: the extra train scenes added, then every train scene augmented, then
    ``procedural`` scenes of the data set's kind (``rllabel.data.procedural``) appended to the train split; they
    come last, unaugmented, because they are already drawn from a distribution and ``procedural`` is their count."""
    out = augment_train_split(add_extra_train(dataset, extra), augment)
    if not procedural:
        return out
    from rllabel.data.procedural import procedural_dataset

    return procedural_dataset(out, procedural, procedural_seed, procedural_params)
