"""Atomic file writes (no GL): the error every file writer raises, the checks of an output folder
or target before anything is written, and :func:`atomic_write` / :func:`atomic_path`.

Every writer (:mod:`render.output.image_files`, :mod:`render.output.csv_files`, the grid files of
:mod:`render.analysis`) goes through :func:`atomic_write` / :func:`atomic_path`: the data is written to a
temporary file in the target's directory, flushed and fsynced, then renamed over the target with
``os.replace``. A failure at any point removes the temporary file and leaves an existing target
untouched; a missing or unwritable directory is reported before anything is written.
"""
from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from sky_models.errors import InputError

__all__ = [
    "ExportError",
    "atomic_path",
    "atomic_write",
]


class ExportError(InputError):
    """A file could not be written (or read back): the message names the path and the reason."""


def _file_mode(path: Path) -> int:
    """Permission bits for the result: those of the file it replaces, else 0o666 less the umask
    (mkstemp makes 0o600)."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        pass
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o644


def prepare_folder(path, label: str | None = None) -> Path:
    """The output folder ``path``, created if missing; ``ExportError`` (named ``label``, default the
    path) when a file is in its place or it cannot be created."""
    out = Path(path)
    label = label or str(out)
    if out.exists() and not out.is_dir():
        raise ExportError(f"{label}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"{label}: cannot create the folder ({exc.strerror or exc})") from None
    return out


def check_target(path: Path) -> None:
    """Refuse a path that cannot be written (clear message, nothing left behind): a missing or
    unwritable directory, a directory in its place, or a filesystem that takes no files there
    (/proc, read-only mounts: a test file is created and removed; root passes permission bits)."""
    path = Path(path)
    parent = path.parent
    if not parent.exists():
        raise ExportError(f"cannot write {path}: directory {parent} does not exist")
    if not parent.is_dir():
        raise ExportError(f"cannot write {path}: {parent} is not a directory")
    if path.is_dir():
        raise ExportError(f"cannot write {path}: it is a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ExportError(f"cannot write {path}: directory {parent} is not writable")
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=".check")
    except OSError as exc:   # e.g. /proc: "No such file or directory" for a folder that exists
        raise ExportError(f"cannot write {path}: directory {parent} takes no new files "
                          f"({exc.strerror or exc})") from None
    os.close(fd)
    _remove_quietly(Path(probe))


def _remove_quietly(tmp: Path) -> None:
    try:
        tmp.unlink()
    except FileNotFoundError:
        pass
    except OSError:  # pragma: no cover - nothing more we can do
        pass


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` when the block succeeds.

    For libraries that insist on a file name (OpenEXR). The caller writes the temporary file
    and closes it inside the block; it is then fsynced and renamed.

    Parameters
    ----------
    path : str or PathLike
        The final file.

    Yields
    ------
    Path
        The temporary file (already created, empty) in the same directory.

    Raises
    ------
    ExportError
        The directory is missing, not a directory or not writable (before anything is
        written), or an OS error while writing or renaming. Any other exception from the block
        propagates unchanged; in every failure the temporary file is removed and an existing
        target is left as it was.
    """
    path = Path(path)
    check_target(path)
    try:
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise ExportError(f"cannot write {path}: {exc.strerror or exc}") from exc
    os.close(fd)
    tmp = Path(name)
    try:
        try:
            yield tmp
            os.chmod(tmp, _file_mode(path))
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, path)
        except OSError as exc:
            raise ExportError(f"cannot write {path}: {exc.strerror or exc}") from exc
    except BaseException:
        _remove_quietly(tmp)
        raise
    _fsync_dir(path.parent)


@contextmanager
def atomic_write(
    path: str | os.PathLike,
    mode: str = "wb",
    *,
    encoding: str | None = None,
    newline: str | None = None,
) -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; replace ``path`` with it on success.

    Parameters
    ----------
    path : str or PathLike
        The final file.
    mode : {"wb", "w", "wt"}
        Binary or text.
    encoding, newline : str, optional
        For text mode, as for :func:`open` (encoding defaults to UTF-8).

    Yields
    ------
    file object
        Open on the temporary file (its ``name`` is the temporary path).

    Raises
    ------
    ExportError
        As for :func:`atomic_path`; the target is untouched on any failure.
    InputError
        An unsupported mode.
    """
    if mode not in ("wb", "w", "wt"):
        raise InputError(f"atomic_write mode must be 'wb', 'w' or 'wt', got {mode!r}")
    if "b" not in mode and encoding is None:
        encoding = "utf-8"
    with atomic_path(path) as tmp:
        kwargs = {} if "b" in mode else {"encoding": encoding, "newline": newline}
        with open(tmp, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
