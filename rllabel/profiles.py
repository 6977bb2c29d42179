"""The one place that decides which of the paper's two task settings a data set gets.

The paper has two settings: NBA (a court: ten fast players, label squares of 1.2 m, move unit 3 m/s, its
own reward weights, curriculum and force weights) and STU (a campus: pedestrians who enter and leave,
squares of 1.5 m, move unit 2 m/s). Every data set is played under one of them: ``nba`` and
``synthetic-court`` (and any court-like file) as NBA, ``stu`` and ``synthetic-campus`` (and any
pedestrian folder) as STU. Every setting that differs between the two (the environment defaults, the
training defaults, the tuned force weights, the authors' default policy) is looked up by the profile's key
from here, so that one data set never mixes both.
"""

from __future__ import annotations

from dataclasses import dataclass

from rllabel.errors import RLLabelError


@dataclass(frozen=True)
class Profile:
    key: str
    """'nba' or 'stu': the settings family (the key of every per-setting table)."""
    kind: str
    """'court' or 'campus': the scene the objects move in (MJCF scene, viewer floor, data loader)."""


NBA = Profile("nba", "court")
STU = Profile("stu", "campus")
BY_KIND = {"court": NBA, "campus": STU}
BY_NAME = {"nba": NBA, "synthetic-court": NBA, "court": NBA, "stu": STU, "synthetic-campus": STU, "campus": STU}
"""Names whose profile is known without loading the data (data set names and the two kinds)."""


def profile(dataset, default: Profile | None = None) -> Profile:
    """The profile of a loaded data set (by its kind), or of a data set or kind name.

    An unknown name (a user's file, recorded only by name in an old checkpoint) gives ``default`` when one
    is given and a clear error otherwise.
    """
    kind = getattr(dataset, "kind", None)
    if kind is not None:
        if kind not in BY_KIND:
            raise RLLabelError(f"data set {getattr(dataset, 'name', '?')!r} has unknown kind {kind!r}; "
                               f"expected one of {', '.join(BY_KIND)}")
        return BY_KIND[kind]
    name = str(dataset).strip().lower()
    if name in BY_NAME:
        return BY_NAME[name]
    if default is not None:
        return default
    raise RLLabelError(f"cannot tell whether {dataset!r} is court-like (NBA settings) or campus-like (STU "
                       f"settings); use one of {', '.join(sorted(BY_NAME))}")
