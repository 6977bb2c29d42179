"""Strict reading of numeric text tables, with errors that name the file and the line.

Why not ``np.loadtxt``: its errors speak of "row 3, column 2" of an anonymous stream, treat a missing column and a
truncated last line alike, and stop at the first blank field even in a column we do not need. Every loader here
reads through :func:`parse_rows` instead, so each problem a user can cause (a cut-off download, an edited cell, a
stray ``nan``) becomes one :class:`~rllabel.errors.DataError` sentence that says which file, which line and why.
The pure-Python parse costs about 1 s per million numbers, which is paid once: datasets are cached.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from rllabel.errors import DataError


def require_file(path: str | Path) -> Path:
    """Return ``path`` as a :class:`Path`, or raise a clear error if it is not an existing file."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: no such file")
    if not path.is_file():
        raise DataError(f"{path}: not a file")
    return path


def read_text(path: str | Path) -> str:
    """Read a text file (UTF-8, BOM tolerated), turning I/O and decoding problems into :class:`DataError`."""
    path = require_file(path)
    try:
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot be read ({exc.strerror or exc})") from None


def parse_rows(
    path: str | Path,
    lines: Sequence[str],
    columns: Sequence[str],
    *,
    delimiter: str | None = ",",
    first_line_no: int = 1,
    optional: Sequence[str] = (),
) -> np.ndarray:
    """Parse ``lines`` into a float array of shape ``[rows, len(columns)]``.

    Args:
        path: The file the lines came from (only used in messages).
        lines: The data lines, header already removed. Blank lines are skipped.
        columns: Column names, for messages; their number is the required number of fields per row.
        delimiter: Field separator; ``None`` splits on any run of whitespace (tabs or spaces).
        first_line_no: The 1-based line number of ``lines[0]`` in the file, so messages point at the real line.
        optional: Columns that may be blank (read as NaN); every other column must hold a finite number.

    Raises:
        DataError: No data rows; a row with the wrong number of fields (called truncated when it is the last line
            and too short, which is what an interrupted download or copy leaves behind); a non-numeric field; NaN or
            infinity in a required column.
    """
    ncols = len(columns)
    opt = np.array([c in optional for c in columns])
    out: list[list[float]] = []
    last = len(lines) - 1
    while last >= 0 and not lines[last].strip():
        last -= 1
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        fields = line.split(delimiter)
        if len(fields) != ncols:
            where = f"{path}: line {first_line_no + i}"
            if i == last and len(fields) < ncols:
                raise DataError(
                    f"{where}: truncated row (the last line has {len(fields)} of {ncols} fields; "
                    "was the file cut short?)"
                )
            raise DataError(f"{where}: malformed row, expected {ncols} fields ({', '.join(columns)}), "
                            f"got {len(fields)}: {line.strip()[:80]!r}")
        try:
            out.append([float(f) if f.strip() else math.nan for f in fields])
        except ValueError:
            for name, f in zip(columns, fields):
                try:
                    float(f)
                except ValueError:
                    if f.strip():
                        raise DataError(f"{path}: line {first_line_no + i}: non-numeric value {f.strip()[:40]!r} "
                                        f"in column {name}") from None
            raise  # pragma: no cover - float() failed on no field
    if not out:
        raise DataError(f"{path}: no data rows (the file is empty)")
    table = np.asarray(out, dtype=np.float64)
    bad = ~np.isfinite(table)
    # Blank optional fields are NaN on purpose; blank required fields and nan/inf text anywhere required are errors.
    bad[:, opt] = np.isinf(table[:, opt])
    if bad.any():
        r, c = np.argwhere(bad)[0]
        row_lines = [k for k, line in enumerate(lines) if line.strip()]
        raw = lines[row_lines[r]].split(delimiter)[c].strip()
        what = "a blank field" if not raw else f"a non-finite value {raw!r} (NaN or infinity)"
        raise DataError(f"{path}: line {first_line_no + row_lines[r]}: {what} in column {columns[c]}")
    return table


def row_line(lines: Sequence[str], row: int, first_line_no: int = 1) -> int:
    """The 1-based file line of data row ``row`` of :func:`parse_rows` (which skips blank lines), so that a
    loader's check on the parsed table can name the line, as parse_rows' own errors do."""
    count = -1
    for k, line in enumerate(lines):
        if line.strip():
            count += 1
            if count == row:
                return first_line_no + k
    raise IndexError(f"no data row {row}")


def split_header(path: str | Path, text: str, expected: Sequence[str] | None = None) -> tuple[list[str], list[str]]:
    """Split ``text`` into its header fields and the data lines (CRLF tolerated).

    Raises:
        DataError: The file is empty, or its header differs from ``expected`` (when given).
    """
    lines = text.splitlines()
    if not lines or not any(line.strip() for line in lines):
        raise DataError(f"{path}: the file is empty")
    header = [h.strip() for h in lines[0].split(",")]
    if expected is not None and header != list(expected):
        raise DataError(f"{path}: unexpected header {lines[0].strip()[:80]!r}, expected {','.join(expected)!r}")
    return header, lines[1:]
