"""More training scenes from the same recordings: the mirror image and the recording played backwards.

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

import numpy as np

from rllabel.data.registry import Dataset
from rllabel.data.trajectories import Trajectories, map_frame_meta
from rllabel.errors import RLLabelError

AUGMENTATIONS = ("mirror", "reverse")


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
