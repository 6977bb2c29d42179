"""Small helpers shared across subpackages."""

from __future__ import annotations


def plain(x):
    """Tuples to lists, recursively: a dataclass ``asdict`` made JSON-ready."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    return x
