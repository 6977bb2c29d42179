"""Where rllabel finds the files it ships beside its code: MJCF scenes, training recipes and trained policies.

In the repository these live at the top level (``assets/mjcf/``, ``recipes/``, ``policies/``) where a reader
finds them. A wheel cannot install top-level folders next to a package, so the build copies them into the
package as ``rllabel/_resources/{assets/mjcf,recipes,policies}`` (see ``setup.py``; the big run records under
``policies/records`` stay out). This module is the one lookup both cases go through:

* an installed wheel: the copies in ``rllabel/_resources``;
* a source checkout or an editable install (``pip install -e .``): the repository's own folders, so an edit
  to a scene file or a recipe takes effect without reinstalling.

Every path-finding caller (the scene builder, ``rllabel demo``, ``rllabel bench``, the evaluation's git
revision) uses these functions instead of counting ``parents[...]`` from its own file.
"""

from __future__ import annotations

from pathlib import Path

from rllabel.errors import RLLabelError

PACKAGE_DIR = Path(__file__).resolve().parent
PACKAGED = PACKAGE_DIR / "_resources"
"""The copies a built wheel carries (absent in a source checkout)."""

SHIPPED_POLICIES = ("nba", "stu")


def repo_root() -> Path | None:
    """The source checkout this package is imported from, or None for an installed wheel.

    A checkout is recognised by its ``pyproject.toml`` and ``assets/mjcf`` beside the package directory; an
    installed package sits in ``site-packages``, which has neither.
    """
    root = PACKAGE_DIR.parent
    if (root / "pyproject.toml").is_file() and (root / "assets" / "mjcf").is_dir():
        return root
    return None


def _resource(*parts: str) -> Path:
    """``parts`` under the packaged copies when they exist (an installed wheel), else under the checkout."""
    packaged = PACKAGED.joinpath(*parts)
    if packaged.exists():
        return packaged
    root = repo_root()
    if root is not None:
        return root.joinpath(*parts)
    raise RLLabelError(f"rllabel's {'/'.join(parts)} folder is missing: neither {packaged} (an installed package) "
                       f"nor a source checkout next to {PACKAGE_DIR} has it; reinstall rllabel")


def assets_dir() -> Path:
    """The MJCF scene files (``court.xml``, ``campus.xml`` and their ``common/`` includes)."""
    return _resource("assets", "mjcf")


def recipes_dir() -> Path:
    """The training recipes (``*.toml``) that ``rllabel train`` can start from."""
    return _resource("recipes")


def policies_dir() -> Path:
    """The shipped trained policies (``nba.pt``, ``stu.pt`` and their ONNX exports)."""
    return _resource("policies")


def shipped_policy(name: str, suffix: str = ".pt") -> Path:
    """The shipped policy of data set ``name`` ('nba' or 'stu'): ``.pt`` for rllabel, ``.onnx`` for the runtime.

    The path may not exist (a checkout without the file); callers that need it check ``is_file()``.
    """
    if name not in SHIPPED_POLICIES or suffix not in (".pt", ".onnx"):
        raise RLLabelError(f"no shipped policy {name!r}{suffix}: rllabel ships "
                           + ", ".join(f"{n}.pt / {n}.onnx" for n in SHIPPED_POLICIES))
    return policies_dir() / f"{name}{suffix}"
