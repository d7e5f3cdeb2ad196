"""Atomic exports: real files under tmp_path, read back with Pillow, OpenEXR and csv directly."""
from __future__ import annotations

import csv
import json
import os

import numpy as np
import OpenEXR
import pytest
from PIL import Image

from render.output.atomic_files import ExportError, atomic_write
from render.output.csv_files import write_csv
from render.output.image_files import read_exr, read_exr_channels, write_exr, write_png
from sky_models.errors import InputError

SETTINGS = {
    "sky": {"model": "cie", "type": 12, "zenith_luminance_cd_m2": 8000.0},
    "discretisation": {"dtheta_deg": 5.0, "dphi_deg": 5.0},
    "mode": "bits",
    "slices": [4, 16],
    "note": "Sapporo, caf\u00e9 \u2014 \u6771",
    "flag": True,
    "nothing": None,
}


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def _listing(directory) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


# --- PNG ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape, mode", [((7, 5, 3), "RGB"), ((7, 5, 4), "RGBA"), ((7, 5), "L")])
def test_png_round_trip_equals_array_and_keeps_metadata(tmp_path, shape, mode):
    rng = np.random.default_rng(1)
    arr = rng.integers(0, 256, shape, dtype=np.uint8)
    meta = {"skylight_settings": json.dumps(SETTINGS, ensure_ascii=False), "Software": "Skylight"}
    out = write_png(tmp_path / "view.png", arr, meta)
    assert out == tmp_path / "view.png"
    with Image.open(out) as im:
        assert im.mode == mode and im.size == (shape[1], shape[0])
        np.testing.assert_array_equal(np.asarray(im), arr)
        assert im.text["Software"] == "Skylight"
        assert json.loads(im.text["skylight_settings"]) == SETTINGS
    assert _listing(tmp_path) == ["view.png"]


def test_png_file_gets_normal_permissions(tmp_path):
    out = write_png(tmp_path / "p.png", np.zeros((2, 2, 3), np.uint8))
    assert os.stat(out).st_mode & 0o777 == 0o666 & ~_umask()


@pytest.mark.parametrize(
    "arr, meta, message",
    [
        (np.zeros((4, 4, 3), np.float32), None, "uint8"),
        (np.zeros((4, 4, 2), np.uint8), None, r"\(H, W, 3\)"),
        (np.zeros((0, 4, 3), np.uint8), None, r"\(H, W, 3\)"),
        (np.zeros((4, 4, 3), np.uint8), {"k": 3}, "str to str"),
        (np.zeros((4, 4, 3), np.uint8), {"": "x"}, "1-79"),
    ],
)
def test_png_rejects_bad_input_and_writes_nothing(tmp_path, arr, meta, message):
    with pytest.raises(InputError, match=message):
        write_png(tmp_path / "bad.png", arr, meta)
    assert _listing(tmp_path) == []


# --- EXR ---------------------------------------------------------------------------------------


def _exr_data(h=9, w=13):
    rng = np.random.default_rng(5)
    E = rng.uniform(0, 1e5, (h, w)).astype(np.float32)
    E[0, 0] = np.nan
    E[0, 1] = np.inf
    E[0, 2] = np.float32(1e-42)  # subnormal
    E[0, 3] = -0.0
    rgb = rng.uniform(0, 3e4, (h, w, 3)).astype(np.float32)
    return E, rgb


def test_exr_round_trip_is_bit_exact_with_float_channels_and_settings(tmp_path):
    E, rgb = _exr_data()
    sc = (E / np.float32(12345.0)).astype(np.float32)
    out = write_exr(tmp_path / "result.exr", E, rgb, SETTINGS, {"sky_component": sc})
    assert out == tmp_path / "result.exr"
    assert _listing(tmp_path) == ["result.exr"]

    # read with OpenEXR directly, not through read_exr
    exr = OpenEXR.File(str(out), separate_channels=True)
    channels = exr.channels()
    header = dict(exr.header())
    assert set(channels) == {"illuminance", "R", "G", "B", "sky_component"}
    for name, ch in channels.items():
        assert ch.type() == OpenEXR.FLOAT, name
        assert ch.pixels.dtype == np.float32 and ch.pixels.shape == E.shape
    np.testing.assert_array_equal(channels["illuminance"].pixels.view(np.uint32), E.view(np.uint32))
    for k, c in enumerate("RGB"):
        np.testing.assert_array_equal(channels[c].pixels.view(np.uint32), rgb[..., k].view(np.uint32))
    np.testing.assert_array_equal(channels["sky_component"].pixels.view(np.uint32), sc.view(np.uint32))
    assert isinstance(header["skylight_settings"], str)
    assert json.loads(header["skylight_settings"]) == SETTINGS
    assert header["units"] == "illuminance: lx"

    # and through read_exr
    E2, rgb2, settings2 = read_exr(out)
    assert E2.dtype == np.float32 and rgb2.dtype == np.float32 and rgb2.shape == rgb.shape
    np.testing.assert_array_equal(E2.view(np.uint32), E.view(np.uint32))
    np.testing.assert_array_equal(rgb2.view(np.uint32), rgb.view(np.uint32))
    assert settings2 == SETTINGS
    extra = read_exr_channels(out)
    np.testing.assert_array_equal(extra["sky_component"].view(np.uint32), sc.view(np.uint32))


def test_exr_rows_stay_top_down(tmp_path):
    E = np.arange(12, dtype=np.float32).reshape(4, 3)  # row 0 = top
    rgb = np.repeat(E[..., None], 3, axis=2)
    E2, _, _ = read_exr(write_exr(tmp_path / "o.exr", E, rgb, {}))
    np.testing.assert_array_equal(E2, E)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"rgb_linear": np.zeros((9, 12, 3), np.float32)}, "rgb_linear.*shape"),
        ({"rgb_linear": np.zeros((9, 13), np.float32)}, "rgb_linear.*shape"),
        ({"illuminance": np.zeros((9, 13, 1), np.float32)}, "illuminance"),
        ({"illuminance": np.zeros((9, 13), complex)}, "real numbers"),
        ({"settings": {"bad": object()}}, "JSON"),
        ({"settings": {"nan": float("nan")}}, "JSON"),
        ({"settings": [1, 2]}, "dict"),
        ({"extra_channels": {"R": np.zeros((9, 13), np.float32)}}, "extra EXR channel name 'R'"),
        ({"extra_channels": {"x": np.zeros((3, 3), np.float32)}}, "'x' has shape"),
    ],
)
def test_exr_bad_input_leaves_existing_target_untouched(tmp_path, kwargs, message):
    target = tmp_path / "result.exr"
    target.write_bytes(b"previous export")
    E, rgb = _exr_data()
    args = {"illuminance": E, "rgb_linear": rgb, "settings": SETTINGS} | kwargs
    with pytest.raises(InputError, match=message):
        write_exr(target, **args)
    assert target.read_bytes() == b"previous export"
    assert _listing(tmp_path) == ["result.exr"]


def test_exr_library_failure_leaves_target_untouched_and_no_temp_file(tmp_path):
    # a NUL in a channel name passes our checks but OpenEXR refuses it while writing
    target = tmp_path / "result.exr"
    target.write_bytes(b"previous export")
    E, rgb = _exr_data()
    with pytest.raises(ExportError, match="result.exr.*OpenEXR"):
        write_exr(target, E, rgb, SETTINGS, {"a\x00b": E})
    assert target.read_bytes() == b"previous export"
    assert _listing(tmp_path) == ["result.exr"]


def test_read_exr_errors_name_the_path(tmp_path):
    missing = tmp_path / "none.exr"
    with pytest.raises(ExportError, match="none.exr"):
        read_exr(missing)
    junk = tmp_path / "junk.exr"
    junk.write_bytes(b"not an exr at all")
    with pytest.raises(ExportError, match="junk.exr"):
        read_exr(junk)
    # a valid EXR without the Skylight channels
    other = tmp_path / "other.exr"
    OpenEXR.File({}, {"Z": np.zeros((2, 2), np.float32)}).write(str(other))
    with pytest.raises(ExportError, match="missing channels"):
        read_exr(other)


# --- atomic write ------------------------------------------------------------------------------


def test_missing_directory_raises_naming_path_and_creates_nothing(tmp_path):
    target = tmp_path / "no_such_dir" / "view.png"
    with pytest.raises(ExportError) as info:
        write_png(target, np.zeros((2, 2, 3), np.uint8))
    assert str(target) in str(info.value) and "does not exist" in str(info.value)
    assert _listing(tmp_path) == []
    with pytest.raises(ExportError, match="does not exist"):
        write_exr(target.with_suffix(".exr"), np.zeros((2, 2), np.float32),
                  np.zeros((2, 2, 3), np.float32), {})
    with pytest.raises(ExportError, match="does not exist"):
        write_csv(target.with_suffix(".csv"), ["a"], [[1]])
    assert _listing(tmp_path) == []


def test_regular_file_as_directory_raises_for_root_too(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("I am a file")
    target = afile / "x.png"
    with pytest.raises(ExportError) as info:
        write_png(target, np.zeros((2, 2, 3), np.uint8))
    assert str(target) in str(info.value) and "not a directory" in str(info.value)
    assert _listing(tmp_path) == ["afile"] and afile.read_text() == "I am a file"


NOBODY = 65534   # the unprivileged user and group of Debian and most Linux systems


def _message_as_nobody(action) -> str:
    """Run ``action`` in a forked child as user nobody; its exception as "Type: message", or "no error"."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:   # the child: drop root, try, report, exit without running the parent's cleanup
        os.close(read_end)
        try:
            os.setgid(NOBODY)
            os.setuid(NOBODY)
            action()
            message = "no error"
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            message = f"{type(exc).__name__}: {exc}"
        os.write(write_end, message.encode())
        os._exit(0)
    os.close(write_end)
    data = b""
    while chunk := os.read(read_end, 4096):
        data += chunk
    os.close(read_end)
    os.waitpid(pid, 0)
    return data.decode()


def test_read_only_directory_raises():
    """A directory the user may not write into is refused before anything is written. Root passes
    permission bits (and CI runs as root): there the write is tried as user nobody, in a child."""
    import shutil
    import tempfile
    from pathlib import Path

    base = Path(tempfile.mkdtemp(prefix="skylight-ro-"))   # /tmp: nobody may reach it
    base.chmod(0o755)
    ro = base / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        def write():
            write_csv(ro / "t.csv", ["a"], [[1]])

        if hasattr(os, "geteuid") and os.geteuid() == 0:
            outcome = _message_as_nobody(write)
        else:
            with pytest.raises(ExportError) as info:
                write()
            outcome = f"ExportError: {info.value}"
        assert outcome.startswith("ExportError: ") and f"directory {ro} is not writable" in outcome, outcome
        assert _listing(ro) == []
    finally:
        ro.chmod(0o755)
        shutil.rmtree(base)


def test_target_that_is_a_directory_raises(tmp_path):
    (tmp_path / "out.png").mkdir()
    with pytest.raises(ExportError, match="is a directory"):
        write_png(tmp_path / "out.png", np.zeros((2, 2, 3), np.uint8))


def test_exception_midway_leaves_target_untouched_and_no_temp_file(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("old,content\n")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_write(target, "w") as fh:
            fh.write("new,half,written\n" * 1000)
            fh.flush()
            assert os.path.dirname(fh.name) == str(tmp_path)  # temp file beside the target
            assert len(_listing(tmp_path)) == 2
            raise RuntimeError("boom")
    assert target.read_text() == "old,content\n"
    assert _listing(tmp_path) == ["table.csv"]


def test_oserror_midway_becomes_export_error_and_cleans_up(tmp_path):
    target = tmp_path / "t.bin"
    target.write_bytes(b"keep")
    with pytest.raises(ExportError, match="t.bin"):
        with atomic_write(target) as fh:
            fh.write(b"partial")
            os.close(fh.fileno())  # the final flush/fsync now fails with EBADF
    assert target.read_bytes() == b"keep"
    assert _listing(tmp_path) == ["t.bin"]


def test_successful_write_replaces_target_and_keeps_its_mode(tmp_path):
    target = tmp_path / "t.bin"
    target.write_bytes(b"old")
    target.chmod(0o640)
    with atomic_write(target) as fh:
        fh.write(b"new bytes")
        assert target.read_bytes() == b"old"  # not visible until the block ends
    assert target.read_bytes() == b"new bytes"
    assert os.stat(target).st_mode & 0o777 == 0o640
    assert _listing(tmp_path) == ["t.bin"]


def test_atomic_write_rejects_bad_mode(tmp_path):
    with pytest.raises(InputError, match="mode"):
        with atomic_write(tmp_path / "x", "ab"):
            pass
    assert _listing(tmp_path) == []


# --- CSV ---------------------------------------------------------------------------------------


def test_csv_content_exact(tmp_path):
    rows = [[1, 2.5, "a,b", True, None], [np.int64(3), np.float32(0.1), "plain", False, float("nan")]]
    out = write_csv(tmp_path / "probes.csv", ["id", "E [lx]", "name", "ok", "x"], rows)
    assert out.read_bytes() == (
        b'id,E [lx],name,ok,x\n1,2.5,"a,b",true,\n3,0.1,plain,false,nan\n'
    )


def test_csv_array_round_trip_and_format(tmp_path):
    arr = np.array([[1.0, 123456.789], [2.0, 1e-9]])
    out = write_csv(tmp_path / "a.csv", ["x [m]", "E [lx]"], arr, float_format="%.3f")
    with open(out, newline="", encoding="utf-8") as fh:
        table = list(csv.reader(fh))
    assert table == [["x [m]", "E [lx]"], ["1.000", "123456.789"], ["2.000", "0.000"]]
    out = write_csv(tmp_path / "b.csv", ["x", "y"], arr)
    with open(out, newline="") as fh:
        back = np.array(list(csv.reader(fh))[1:], dtype=float)
    np.testing.assert_allclose(back, arr, rtol=1e-5)
    empty = write_csv(tmp_path / "c.csv", ["x", "y"], np.empty((0, 2)))
    assert empty.read_text() == "x,y\n"


@pytest.mark.parametrize(
    "header, rows, fmt, message",
    [
        (["a", "b"], [[1, 2], [3]], "%.6g", "row 1 has 1 cells"),
        (["a"], np.zeros((2, 2, 2)), "%.6g", "2-D"),
        ([], [], "%.6g", "at least one column"),
        (["a"], [[object()]], "%.6g", "CSV cell"),
        (["a"], [[1.0]], "%d %d", "float_format"),
    ],
)
def test_csv_bad_input_leaves_target_untouched(tmp_path, header, rows, fmt, message):
    target = tmp_path / "t.csv"
    target.write_text("old\n")
    with pytest.raises(InputError, match=message):
        write_csv(target, header, rows, float_format=fmt)
    assert target.read_text() == "old\n"
    assert _listing(tmp_path) == ["t.csv"]
