"""Small helpers shared across subpackages."""

from __future__ import annotations


def plain(x):
    """Tuples to lists, recursively: a dataclass ``asdict`` made JSON-ready."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    return x


def from_plain(cls, d: dict, what: str | None = None):
    """The dataclass ``cls`` from a dict written by :func:`plain` (``asdict``): nested dataclasses are rebuilt
    and lists become tuples where the field holds a tuple.

    Fields missing from ``d`` keep their defaults (a record written before the field existed); a key that is
    not a field is refused with a clear error (a record from a newer rllabel, or a corrupt one).
    """
    import dataclasses
    import typing

    from rllabel.errors import RLLabelError

    if not isinstance(d, dict):
        raise RLLabelError(f"{what or cls.__name__} should be a mapping, got {type(d).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise RLLabelError(f"{what or cls.__name__} has unknown settings {', '.join(unknown)} "
                           f"(written by a newer rllabel, or not an rllabel record)")
    out = {}
    for k, v in d.items():
        hint = hints.get(k)
        if dataclasses.is_dataclass(hint) and isinstance(v, dict):
            v = from_plain(hint, v, f"{what or cls.__name__}.{k}")
        elif isinstance(v, list) and _holds_tuple(hint):
            v = _tuples(v)
        out[k] = v
    return cls(**out)


def _holds_tuple(hint) -> bool:
    import typing

    if typing.get_origin(hint) is tuple:
        return True
    return any(_holds_tuple(a) for a in typing.get_args(hint)) if typing.get_origin(hint) is not None else False


def _tuples(x):
    return tuple(_tuples(v) for v in x) if isinstance(x, list) else x
