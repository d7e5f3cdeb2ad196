"""Image files (no GL): PNG for display images (with text chunks, e.g. the settings JSON),
single-part scanline OpenEXR for the float illuminance and the linear view (ZIP compression, the
render settings in a header attribute), and reading them and their embedded settings back.

Every file is written through :func:`render.output.atomic_files.atomic_write` / ``atomic_path``.
"""
from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from render.output.atomic_files import ExportError, atomic_path, atomic_write
from render.stages import stage
from sky_models.errors import InputError

__all__ = [
    "EXR_SETTINGS_ATTRIBUTE",
    "read_exr",
    "read_exr_channels",
    "write_exr",
    "write_png",
]


#: EXR header attribute holding the render settings as a JSON string.
EXR_SETTINGS_ATTRIBUTE = "skylight_settings"
#: EXR channels written by :func:`write_exr`; extra channels may not reuse these names.
EXR_CHANNELS = ("illuminance", "R", "G", "B")


# --- PNG ---------------------------------------------------------------------------------------


@stage("write image")
def write_png(
    path: str | os.PathLike, rgb_uint8: np.ndarray, metadata: Mapping[str, str] | None = None
) -> Path:
    """Write an 8-bit image as PNG, with optional text chunks.

    Parameters
    ----------
    path : str or PathLike
    rgb_uint8 : ndarray of uint8, shape (H, W, 3), (H, W, 4) or (H, W)
        Row 0 is the top of the image.
    metadata : mapping of str to str, optional
        Stored as PNG text chunks (tEXt, or iTXt for non-Latin-1 text), e.g. the settings JSON.
        Keys are 1-79 Latin-1 characters.

    Returns ``path``. Raises InputError for wrong dtype or shape, or invalid metadata, and
    ExportError where the file cannot be written (nothing is left behind).
    """
    from PIL import Image
    from PIL.PngImagePlugin import PngInfo

    arr = np.asarray(rgb_uint8)
    if arr.dtype != np.uint8:
        raise InputError(f"PNG image must be uint8, got {arr.dtype} (for {path})")
    if not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] in (3, 4))) or 0 in arr.shape:
        raise InputError(f"PNG image must be (H, W), (H, W, 3) or (H, W, 4), got {arr.shape} (for {path})")
    info = PngInfo()
    for key, value in (metadata or {}).items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise InputError(f"PNG metadata must map str to str, got {key!r}: {type(value).__name__}")
        try:
            key.encode("latin-1")
        except UnicodeEncodeError as exc:
            raise InputError(f"PNG metadata key {key!r} is not Latin-1") from exc
        if not 1 <= len(key) <= 79:
            raise InputError(f"PNG metadata key {key!r} must be 1-79 characters")
        info.add_text(key, value)
    image = Image.fromarray(np.ascontiguousarray(arr))
    with atomic_write(path, "wb") as fh:
        image.save(fh, format="PNG", pnginfo=info)
    return Path(path)


# --- EXR ---------------------------------------------------------------------------------------


def _as_float32_image(name: str, a, shape: tuple[int, ...] | None, path) -> np.ndarray:
    arr = np.asarray(a)
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"EXR channel {name!r} must be real numbers, got {arr.dtype} (for {path})")
    if shape is not None and arr.shape != shape:
        raise InputError(
            f"EXR channel {name!r} has shape {arr.shape}, expected {shape} (for {path})"
        )
    return np.ascontiguousarray(arr, dtype=np.float32)


@stage("write image")
def write_exr(
    path: str | os.PathLike,
    illuminance: np.ndarray,
    rgb_linear: np.ndarray,
    settings: Mapping,
    extra_channels: Mapping[str, np.ndarray] | None = None,
) -> Path:
    """Write the float results as a single-part scanline OpenEXR file (ZIP compression).

    Parameters
    ----------
    path : str or PathLike
    illuminance : ndarray, shape (H, W)
        Illuminance [lx], row 0 at the top; stored as channel "illuminance" (FLOAT).
    rgb_linear : ndarray, shape (H, W, 3)
        Linear view (``albedo / π · E``) [cd/m²]; stored as channels "R", "G", "B" (FLOAT).
    settings : mapping
        JSON-serialisable render settings; stored as the string attribute
        ``skylight_settings``. The attribute ``units`` is ``"illuminance: lx"``, and
        ``rgb_units`` is ``"cd/m2"``.
    extra_channels : mapping of str to ndarray (H, W), optional
        More FLOAT channels (e.g. a sky-component ratio); names may not clash with the above.

    Returns ``path``. Raises InputError for wrong shapes or dtypes, clashing channel names,
    settings that are not JSON, and ExportError where the file cannot be written (nothing is
    left behind).
    """
    import OpenEXR

    E = np.asarray(illuminance)
    if E.ndim != 2 or 0 in E.shape:
        raise InputError(f"illuminance must be a non-empty (H, W) array, got {E.shape} (for {path})")
    E = _as_float32_image("illuminance", E, None, path)
    rgb = _as_float32_image("rgb_linear", rgb_linear, E.shape + (3,), path)
    channels = {
        "illuminance": E,
        "R": np.ascontiguousarray(rgb[..., 0]),
        "G": np.ascontiguousarray(rgb[..., 1]),
        "B": np.ascontiguousarray(rgb[..., 2]),
    }
    for name, arr in (extra_channels or {}).items():
        if not isinstance(name, str) or not name or name in EXR_CHANNELS:
            raise InputError(
                f"extra EXR channel name {name!r} must be a non-empty str other than "
                f"{', '.join(EXR_CHANNELS)} (for {path})"
            )
        channels[name] = _as_float32_image(name, arr, E.shape, path)
    if not isinstance(settings, Mapping):
        raise InputError(f"EXR settings must be a dict, got {type(settings).__name__} (for {path})")
    try:
        settings_json = json.dumps(dict(settings), ensure_ascii=True, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise InputError(f"EXR settings are not JSON-serialisable ({exc}) (for {path})") from exc
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        EXR_SETTINGS_ATTRIBUTE: settings_json,
        "units": "illuminance: lx",
        "rgb_units": "cd/m2",
    }
    with atomic_path(path) as tmp:
        try:
            with OpenEXR.File(header, channels) as exr:
                exr.write(str(tmp))
        except (RuntimeError, ValueError) as exc:
            raise ExportError(f"cannot write {path}: OpenEXR failed: {exc}") from exc
    return Path(path)


def _open_exr(path, header_only: bool = False):
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise ExportError(f"cannot read {path}: no such file")
    try:
        return OpenEXR.File(str(path), separate_channels=True, header_only=header_only)
    except (RuntimeError, ValueError, OSError) as exc:
        raise ExportError(f"cannot read {path}: not a readable OpenEXR file ({exc})") from exc


def read_exr_channels(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """All channels of an EXR file, each as an (H, W) array in its stored dtype.

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    dict of str to ndarray

    Raises
    ------
    ExportError
        Missing or unreadable file.
    """
    with _open_exr(path) as exr:
        return {name: np.array(ch.pixels) for name, ch in exr.channels().items()}


def read_exr(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, dict]:
    """Read a file written by :func:`write_exr`.

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    illuminance : ndarray of float32, shape (H, W)
        [lx]
    rgb : ndarray of float32, shape (H, W, 3)
        Linear view [cd/m²].
    settings : dict
        Parsed from the ``skylight_settings`` attribute.

    Raises
    ------
    ExportError
        Missing or unreadable file, or one without the Skylight channels or settings.
    """
    with _open_exr(path) as exr:
        channels = exr.channels()
        header = dict(exr.header())  # __exit__ empties the live dict
        missing = [c for c in EXR_CHANNELS if c not in channels]
        if missing:
            raise ExportError(f"cannot read {path}: not a Skylight EXR, missing channels {missing}")
        E = np.array(channels["illuminance"].pixels)
        rgb = np.stack([np.asarray(channels[c].pixels) for c in "RGB"], axis=-1)
    raw = header.get(EXR_SETTINGS_ATTRIBUTE)
    if not isinstance(raw, str):
        raise ExportError(f"cannot read {path}: no string attribute {EXR_SETTINGS_ATTRIBUTE!r}")
    try:
        settings = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise ExportError(f"cannot read {path}: {EXR_SETTINGS_ATTRIBUTE!r} is not JSON ({exc})") from exc
    return E, rgb, settings


#: The first bytes of a PNG and of an OpenEXR file.
PNG_MAGIC, EXR_MAGIC = b"\x89PNG", b"\x76\x2f\x31\x01"


def image_kind(path: str | os.PathLike) -> str | None:
    """"png" or "exr" by the file's first bytes (whatever its name), or None."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
    except OSError:
        return None
    return "png" if head == PNG_MAGIC else "exr" if head == EXR_MAGIC else None


def read_embedded_settings(path: str | os.PathLike) -> dict:
    """The settings a Skylight PNG (its ``skylight_settings`` text chunk) or EXR (its header
    attribute) was exported with, as a dict; ``ExportError`` naming the file where it has none."""
    path = Path(path)
    if not path.is_file():
        raise ExportError(f"cannot read {path}: no such file")
    if image_kind(path) == "exr" or (image_kind(path) is None and path.suffix.lower() == ".exr"):
        with _open_exr(path, header_only=True) as exr:      # the settings only: no pixels
            raw = dict(exr.header()).get(EXR_SETTINGS_ATTRIBUTE)
    else:
        from PIL import Image, UnidentifiedImageError

        try:
            with Image.open(path) as image:
                raw = getattr(image, "text", {}).get("skylight_settings")
        except (UnidentifiedImageError, OSError) as exc:
            raise ExportError(f"cannot read {path}: not a readable image ({exc})") from None
    if not isinstance(raw, str):
        raise ExportError(f"{path} holds no Skylight settings (views exported by skylight render or the app do; "
                          "grid pictures do not): give a settings .json file")
    try:
        return json.loads(raw)
    except json.JSONDecodeError as exc:
        raise ExportError(f"{path}: its Skylight settings are not JSON ({exc.msg})") from None
