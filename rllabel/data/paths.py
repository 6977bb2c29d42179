"""Where rllabel finds the public trajectory data.

The data sets are public but not redistributable with the code (see the PROVENANCE.md files next to them), so
rllabel never ships them: it looks for a data folder at run time, and falls back to built-in synthetic scenes,
with :data:`PUBLIC_DATA_HINT` telling the user where the real data lives.
"""

from __future__ import annotations

import os
from pathlib import Path

from rllabel.errors import DataError

ENV_VAR = "RLLABEL_DATA"
"""Environment variable that points rllabel at a data folder (it wins over the default locations)."""

PUBLIC_DATA_HINT = (
    "The public data: UCY 'Crowds by Example' (Lerner et al. 2007), the university students splines students001.vsp, "
    "students003.vsp and uni_examples.vsp (mirrored in github.com/crowdbotp/OpenTraj, datasets/UCY); the NBA SportVU "
    "tracking of CLE @ GSW, 2015-12-25, whose raw logs are mirrored on GitHub in neilmj/BasketballData and "
    "sealneaward/nba-movement-data; and the paper's processed files (nba_full_split.csv, student_all.csv, and in the "
    "git history the per-player pos_data_*.csv) in the ASportsV/RL-Label repository. rllabel looks for "
    "nba/rl_label_processed/nba_full_split.csv and ucy/original_vsp/*.vsp inside one data folder: set "
    f"{ENV_VAR}=/path/to/that/folder to point rllabel at it (default: ../shared/data next to the repository), or "
    "fetch them with 'rllabel data download' (or 'rllabel data download --from DIR' from a local copy)."
)


def _package_repo() -> Path:
    """The repository root: the parent of the ``rllabel`` package directory."""
    return Path(__file__).resolve().parent.parent.parent


def data_root() -> Path | None:
    """Return the folder that holds the public data sets, or ``None`` if there is none.

    Order: ``$RLLABEL_DATA`` if set (it must then be a directory: a user who sets it expects it to be used, so a
    typo is an error rather than a silent fall-back to synthetic data); else ``<repo>/../shared/data``; else
    ``./../shared/data`` relative to the working directory; else the per-user folder that ``rllabel data
    download`` fills (``~/.cache/rllabel``), once it holds data.

    Raises:
        DataError: ``RLLABEL_DATA`` is set but is not a directory.
    """
    env = os.environ.get(ENV_VAR)
    if env:
        path = Path(env).expanduser()
        if not path.is_dir():
            raise DataError(f"{ENV_VAR} is set to {env!r}, which is not a directory")
        return path
    for candidate in (_package_repo().parent / "shared" / "data", Path.cwd().parent / "shared" / "data"):
        if candidate.is_dir():
            return candidate
    from rllabel.data.download import default_dir

    cache = default_dir()
    if any((cache / sub).is_dir() for sub in ("nba", "ucy", "authors_models")):
        return cache
    return None


def data_source() -> str:
    """Where :func:`data_root` found the data, in words (``rllabel data stats`` prints it)."""
    root = data_root()
    if root is None:
        return "no data folder found: built-in synthetic scenes (get the real data with 'rllabel data download')"
    if os.environ.get(ENV_VAR):
        how = f"${ENV_VAR}"
    elif root.parent.name == "shared":
        how = "../shared/data"
    else:
        how = "the per-user folder of 'rllabel data download'"
    return f"{root} ({how})"
