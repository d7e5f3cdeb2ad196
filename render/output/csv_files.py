"""CSV tables (no GL): comma separated, ``\\n`` line ends, UTF-8, one header row; numbers, strings,
bools and None as cells. Written through :func:`render.output.atomic_files.atomic_write`.
"""
from __future__ import annotations

import csv
import math
import numbers
import os
from pathlib import Path

import numpy as np

from render.output.atomic_files import atomic_write
from sky_models.errors import InputError

__all__ = [
    "write_csv",
]


def _cell(v, float_format: str) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return float_format % f
    if v is None:
        return ""
    raise InputError(f"CSV cell must be a number, str, bool or None, got {type(v).__name__}")


def write_csv(
    path: str | os.PathLike,
    header: list[str],
    rows: np.ndarray | list,
    float_format: str = "%.6g",
) -> Path:
    """Write a table as CSV (comma separated, ``\\n`` line ends, UTF-8, one header row).

    Parameters
    ----------
    path : str or PathLike
    header : list of str
        Column names; put units in brackets, e.g. ``"E [lx]"``.
    rows : ndarray, shape (N, len(header)), or list of sequences
        Numbers (floats written with ``float_format``; NaN as ``nan``), strings, bools, None.
    float_format : str
        printf-style format for floats.

    Returns ``path``. Raises InputError for a row of the wrong length, an unsupported cell or a
    bad format, and ExportError where the file cannot be written (nothing is left behind).
    """
    header = [str(h) for h in header]
    if not header:
        raise InputError(f"CSV header must name at least one column (for {path})")
    try:
        float_format % 1.0
    except (TypeError, ValueError) as exc:
        raise InputError(f"float_format {float_format!r} does not format a float") from exc
    if isinstance(rows, np.ndarray):
        if rows.ndim == 1 and rows.size == 0:
            rows = rows.reshape(0, len(header))
        if rows.ndim != 2:
            raise InputError(f"CSV rows must be a 2-D array, got shape {rows.shape} (for {path})")
        rows = rows.tolist()
    table = []
    for i, row in enumerate(rows):
        row = list(row)
        if len(row) != len(header):
            raise InputError(
                f"CSV row {i} has {len(row)} cells, the header has {len(header)} (for {path})"
            )
        table.append([_cell(v, float_format) for v in row])
    with atomic_write(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(table)
    return Path(path)
