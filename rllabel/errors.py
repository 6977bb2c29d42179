"""User-facing errors.

Every problem a user can cause (a missing file, a malformed trajectory, an unknown scene) raises
:class:`RLLabelError` with one clear sentence. The command line catches exactly this type, prints the
message on one line to stderr and exits with status 2, so users never see a traceback for bad input.
"""


class RLLabelError(Exception):
    """A problem with the user's input or environment, explained in one sentence."""


class DataError(RLLabelError):
    """A trajectory file or dataset that cannot be read or does not make sense."""
