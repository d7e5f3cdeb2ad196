"""CLI flags shared by ``render``, ``probe`` and ``plan``: scene, settings file, accuracy, display.

Flags build one ``Settings`` object (DESIGN.md §5): start from ``--settings FILE`` (or the
defaults), then apply every flag given on the command line.
"""
from __future__ import annotations

import argparse
import sys
import time

from app.settings import Settings
from render.accumulation import MODES
from render.false_colour import COLORMAPS
from sky_models.errors import InputError


def add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="scene.toml, a folder holding one, or a bare mesh (OBJ, glTF/GLB, STL, PLY)")
    parser.add_argument("--up", choices=("z", "y"), help="up axis of a bare mesh")
    parser.add_argument("--units", choices=("m", "cm", "mm", "ft", "in"), help="units of a bare mesh")
    parser.add_argument("--settings", metavar="FILE", help="JSON settings file (as saved by the GUI); flags override it")


def add_accuracy_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("accuracy")
    group.add_argument("--mode", choices=MODES, help="accumulation mode (default bits)")
    group.add_argument("--slices", type=int, help="bit-decomposition slices S (default 4)")
    group.add_argument("--bits", type=int, help="fixed-point bits B (default 16)")
    group.add_argument("--shadow-resolution", type=int, help="shadow-map resolution per sky element [texels] (default 1024)")
    group.add_argument("--sun-resolution", type=int, help="the sun's shadow-map resolution [texels] (default 2048)")
    group.add_argument("--no-sun", action="store_true", help="no direct-sun pass")


def add_display_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("display")
    group.add_argument("--view", choices=("falsecolor", "shaded"), help="false-colour illuminance or shaded view")
    group.add_argument("--colormap", choices=COLORMAPS, help="false-colour map")
    group.add_argument("--range", metavar="MIN:MAX", help="false-colour range [lx], e.g. 0:10000 (default automatic)")
    group.add_argument("--log", action="store_true", default=None, help="logarithmic false-colour scale")
    group.add_argument("--contours", type=int, help="number of isolux contour lines")
    group.add_argument("--width", type=int, help="image width [px]")
    group.add_argument("--height", type=int, help="image height [px]")


def _parse_range(text: str) -> list:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--range must be MIN:MAX in lux, e.g. 0:10000, got {text!r}") from None
    return [lo, hi]


def settings_from_args(args: argparse.Namespace) -> Settings:
    """Settings from ``--settings`` (or defaults) with every given flag applied."""
    from app.sky_options import apply_sky_arguments

    settings = Settings.load(args.settings) if getattr(args, "settings", None) else Settings()
    apply_sky_arguments(args, settings)
    acc = settings.accuracy
    for flag, attr in (("mode", "mode"), ("slices", "slices"), ("bits", "bits"),
                       ("shadow_resolution", "shadow_resolution"), ("sun_resolution", "sun_resolution")):
        value = getattr(args, flag, None)
        if value is not None:
            setattr(acc, attr, value)
    if getattr(args, "no_sun", False):
        settings.sun.enabled = False
    disp = settings.display
    for flag in ("view", "colormap", "contours", "width", "height"):
        value = getattr(args, flag, None)
        if value is not None:
            setattr(disp, flag, value)
    if getattr(args, "range", None):
        disp.lux_range = _parse_range(args.range)
    if getattr(args, "log", None):
        disp.log = True
    settings.validate()
    return settings


def load_scene_from_args(args):
    from render.scene import load_scene

    return load_scene(args.scene, up=args.up, units=args.units)


class ProgressLine:
    """A one-line progress bar on stderr (redrawn in place on a terminal)."""

    def __init__(self, label: str, stream=None):
        self.label = label
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self._last = -1.0
        self._start = time.perf_counter()

    def __call__(self, fraction: float, message: str = "") -> None:
        if not self.tty and fraction < 1.0 and fraction - self._last < 0.25:
            return
        self._last = fraction
        width = 30
        filled = int(round(width * max(0.0, min(1.0, fraction))))
        bar = "#" * filled + "-" * (width - filled)
        text = f"{self.label} [{bar}] {100 * fraction:5.1f}% {message} ({time.perf_counter() - self._start:.1f} s)"
        end = "\r" if self.tty and fraction < 1.0 else "\n"
        self.stream.write(text.ljust(100) + end if self.tty else text + "\n")
        self.stream.flush()
