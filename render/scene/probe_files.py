"""Probe files: the points (and normals) where illuminance is asked for.

A table with a header naming ``x,y,z,nx,ny,nz`` (commas, semicolons, tabs or spaces) and any
other columns, or a Radiance points file (``rtrace``'s input: rows of ``x y z dx dy dz``).
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from render.scene.model import Scene, SceneError


def load_probe_points(scene: Scene, path) -> tuple[np.ndarray, np.ndarray]:
    """Read probe points from a table with the columns ``x,y,z,nx,ny,nz`` or a Radiance points
    file (other columns ignored).

    See :func:`read_probe_table`, which also returns the file's columns as read.
    """
    points, normals, _, _ = read_probe_table(scene, path)
    return points, normals


def read_probe_table(scene: Scene, path) -> tuple[np.ndarray, np.ndarray, list[str], list[list[str]]]:
    """Read probe points, once: a table with a header naming ``x,y,z,nx,ny,nz`` and any other
    columns, or a Radiance points file (``rtrace``'s input, as Honeybee and ClimateStudio write
    ``.pts`` grids): rows of ``x y z dx dy dz`` without a header.

    Values may be separated by commas, semicolons, tabs or spaces (the first line decides).
    Coordinates are in the scene's file coordinates (its units and up axis, absolute); blank
    lines and lines starting with ``#`` are skipped.

    Parameters
    ----------
    scene : Scene
        The scene the probes belong to.
    path : str or Path
        The CSV or points file.

    Returns
    -------
    points_local : ndarray (N, 3) float64
        Probe positions, local frame [m].
    normals_local : ndarray (N, 3) float64
        Unit probe normals, local frame [-].
    header : list of str
        The file's column names as written (stripped), every column; a file without a header
        gets ``x,y,z,nx,ny,nz`` and ``column7``, … for any further columns.
    rows : list of list of str
        Each data row's values as written (stripped), one per header column.

    Raises
    ------
    SceneError
        Missing file, missing columns, a row with fewer or more values than the header (empty
        trailing values excepted), a value that is not a finite number, a zero normal, no rows;
        the message names the file and line.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")   # a leading BOM (Excel's "CSV UTF-8") is not part of the header
    except FileNotFoundError:
        raise SceneError(f"{p}: probe file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{p}: cannot read probe file ({exc})") from exc
    lines = list(_content_lines(text))
    if not lines:
        raise SceneError(f"{p}: probe file is empty (expected a header x,y,z,nx,ny,nz, or rows of x y z dx dy dz)")
    first_line, first = lines[0]
    delimiter, names, has_header = _probe_layout(first)
    if names is None:
        raise SceneError(f"{p}:{first_line}: header lacks column(s) {', '.join(_missing_columns(first))} "
                         f"(expected a header x,y,z,nx,ny,nz, separated by commas, semicolons, tabs or spaces, "
                         f"or Radiance's rows of x y z dx dy dz without a header)" + _decimal_comma_hint(first))
    header = [_column_name(h) for h in names]
    cols = [header.index(w) for w in PROBE_COLUMNS]
    data = lines[1:] if has_header else lines
    rows: list[list[float]] = []
    table: list[list[str]] = []
    for lineno, line in data:
        fields = _split(line, delimiter)
        if len(fields) > len(header) and not any(c.strip() for c in fields[len(header):]):
            fields = fields[:len(header)]  # empty trailing values ("...,1,")
        if len(fields) != len(header):
            raise SceneError(f"{p}:{lineno}: expected {len(header)} values, got {len(fields)} "
                             f"({'header ' + ','.join(names) if has_header else 'as on its first line'})")
        vals = []
        for w, c in zip(PROBE_COLUMNS, cols):
            value = fields[c].strip()
            x = _number_or_none(value)
            if x is None:
                raise SceneError(f"{p}:{lineno}: column {w} is not a number: {value!r}"
                                 f"{_decimal_comma_hint(value)}")
            if not math.isfinite(x):
                raise SceneError(f"{p}:{lineno}: column {w} is not finite: {value!r}")
            vals.append(x)
        if vals[3] == 0.0 and vals[4] == 0.0 and vals[5] == 0.0:
            raise SceneError(f"{p}:{lineno}: normal (nx, ny, nz) is zero")
        rows.append(vals)
        table.append([c.strip() for c in fields])
    if not rows:
        raise SceneError(f"{p}: probe file has a header but no rows")
    a = np.array(rows, dtype=np.float64)
    return scene.points_to_local(a[:, :3]), scene.directions_to_local(a[:, 3:]), names, table


PROBE_COLUMNS = ("x", "y", "z", "nx", "ny", "nz")
#: Other names of the normal's columns: Radiance's direction (rtrace's dx dy dz).
NORMAL_ALIASES = {"dx": "nx", "dy": "ny", "dz": "nz"}
#: The separators a header may use, in the order they are tried (None: runs of spaces or tabs).
PROBE_DELIMITERS = (",", ";", "\t", None)
#: The separators of a file without a header: rows of numbers, so any run of white space is one.
ROW_DELIMITERS = (",", ";", None)


def _content_lines(text: str):
    """(line number, stripped line) for each non-blank, non-comment line."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if s and not s.startswith("#"):
            yield lineno, s


def _split(line: str, delimiter: str | None) -> list[str]:
    return line.split() if delimiter is None else next(csv.reader([line], delimiter=delimiter))


def _column_name(name: str) -> str:
    lower = name.strip().lower()
    return NORMAL_ALIASES.get(lower, lower)


def _number_or_none(field: str) -> float | None:
    """The field as a float (a typographic minus, U+2212, read as '-'), None if it is not a number."""
    try:
        return float(field.replace("\u2212", "-"))
    except ValueError:
        return None


def _decimal_comma_hint(text: str) -> str:
    """A hint when ``text`` (a value or a whole line) reads as numbers once its commas are points."""
    if "," not in text:
        return ""
    fields = [f for d in (";", None) for f in _split(text.replace(",", "."), d)]
    if any(_number_or_none(f) is not None for f in fields if "." in f):
        return " (decimals are written with a point here, not a comma)"
    return ""


def _missing_columns(first: str) -> list[str]:
    """The probe columns a header lacks, split by the separator that finds the most of them."""
    found = max(({_column_name(f) for f in _split(first, d)} for d in PROBE_DELIMITERS),
                key=lambda names: len(names & set(PROBE_COLUMNS)))
    return [w for w in PROBE_COLUMNS if w not in found]


def _probe_layout(first: str) -> tuple[str | None, list[str] | None, bool]:
    """(delimiter, column names, whether the first line is a header) of a probe file, from its
    first line. A line of six or more numbers is data (a Radiance points file): its columns are
    named ``x,y,z,nx,ny,nz``, ``column7``, …; names None when no delimiter gives either."""
    for delimiter in ROW_DELIMITERS:
        fields = [f.strip() for f in _split(first, delimiter)]
        while fields and not fields[-1]:
            fields.pop()   # a trailing separator
        if len(fields) >= len(PROBE_COLUMNS) and all(_number_or_none(f) is not None for f in fields):
            extra = [f"column{i + 1}" for i in range(len(PROBE_COLUMNS), len(fields))]
            return delimiter, [*PROBE_COLUMNS, *extra], False
    for delimiter in PROBE_DELIMITERS:
        names = [f.strip() for f in _split(first, delimiter)]
        if set(PROBE_COLUMNS) <= {_column_name(n) for n in names}:
            return delimiter, names, True
    return None, None, False
