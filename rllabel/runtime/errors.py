"""Errors of the deployable runtime.

Both subclass :class:`rllabel.errors.RLLabelError`, so an application can catch the one base class for
everything rllabel reports, and the command line prints them as one line without a traceback.
"""

from __future__ import annotations

from rllabel.errors import RLLabelError


class PlacerInputError(RLLabelError, ValueError):
    """A frame given to :class:`~rllabel.runtime.LabelPlacer` that cannot be used (shape, NaN, camera, time step)."""


class PolicyFileError(RLLabelError):
    """An ONNX policy file that is missing, unreadable or not written by ``rllabel export``."""
