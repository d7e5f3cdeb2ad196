"""``skylight sky``: evaluate a sky model in given directions, or its horizontal illuminance."""
from __future__ import annotations

import csv
import io
import math
import sys
from pathlib import Path

import numpy as np

from app.sky_options import add_sky_arguments, describe_sky, discretisation_from_args, sky_from_args
from sky_models.errors import InputError


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "sky", help="sky luminance in given directions, or unobstructed horizontal illuminance",
        description="Evaluate a sky model: --directions FILE.csv (header dx,dy,dz) prints "
                    "dx,dy,dz,luminance [cd/m²]; --horizontal prints the unobstructed horizontal "
                    "illuminance [lx] by quadrature and by the discretised sum.")
    add_sky_arguments(parser)
    out = parser.add_mutually_exclusive_group(required=True)
    out.add_argument("--directions", metavar="FILE.csv", help="CSV with header dx,dy,dz ('-': stdin); prints dx,dy,dz,luminance_cd_m2")
    out.add_argument("--horizontal", action="store_true",
                     help="print the unobstructed horizontal illuminance [lx]")
    parser.set_defaults(handler=run)


def read_directions_csv(path: str) -> np.ndarray:
    """Read a CSV with header ``dx,dy,dz`` into an (n, 3) array; InputError on any bad row."""
    if path == "-":
        text = sys.stdin.read()
        name = "<stdin>"
    else:
        p = Path(path)
        if not p.is_file():
            raise InputError(f"directions file {path!r} not found")
        text = p.read_text()
        name = path
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"{name}: empty file; expected a header dx,dy,dz")
    header = [c.strip().lower() for c in rows[0]]
    if header != ["dx", "dy", "dz"]:
        raise InputError(f"{name}: header must be dx,dy,dz, got {','.join(rows[0])}")
    out = []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != 3:
            raise InputError(f"{name} line {i}: expected 3 values, got {len(r)}")
        try:
            v = [float(c) for c in r]
        except ValueError:
            raise InputError(f"{name} line {i}: not a number in {','.join(r)}") from None
        if not all(math.isfinite(x) for x in v):
            raise InputError(f"{name} line {i}: NaN or infinite value")
        if v == [0.0, 0.0, 0.0]:
            raise InputError(f"{name} line {i}: zero direction vector")
        out.append(v)
    if not out:
        raise InputError(f"{name}: no directions after the header")
    return np.asarray(out, dtype=np.float64)


def run(args) -> int:
    """Print the CSV of luminances or the horizontal illuminance; InputError on bad input."""
    if args.sky == "none":
        raise InputError("skylight sky needs a sky model; --sky none has no sky to evaluate")
    model = sky_from_args(args)
    if args.directions is not None:
        d = read_directions_csv(args.directions)
        lum = model.luminance(d)
        w = csv.writer(sys.stdout, lineterminator="\n")
        w.writerow(["dx", "dy", "dz", "luminance_cd_m2"])
        for (x, y, z), v in zip(d, lum):
            w.writerow([repr(float(x)), repr(float(y)), repr(float(z)), f"{v:.10g}"])
        return 0
    from sky_models.discretisation import discretise_sky, horizontal_illuminance_quadrature

    opts = discretisation_from_args(args)
    q = horizontal_illuminance_quadrature(model)
    elements = discretise_sky(model, opts.dtheta_deg, opts.dphi_deg, opts.subsamples)
    e = elements.horizontal_illuminance()
    print("\n".join(describe_sky(model)))
    if model.sun is not None:
        p = model.sun.position
        ev = model.sun.direct_normal_illuminance
        print(f"sun: altitude {p.altitude_deg:.4f}°, azimuth {p.azimuth_deg:.4f}°, direct normal "
              + ("illuminance not defined" if ev is None else f"illuminance {ev:.1f} lx"))
    print(f"quadrature: {q:.1f} lx")
    print(f"discretised: {e:.1f} lx (Δθ = {opts.dtheta_deg:g}°, Δφ = {opts.dphi_deg:g}°, "
          f"{len(elements)} elements, {opts.subsamples}×{opts.subsamples} sub-samples)")
    rel = (e - q) / q if q != 0 else 0.0
    print(f"relative difference: {rel:.3e}")
    return 0
