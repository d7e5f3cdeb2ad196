"""Scene loaders: meshes and scene files read, validated and put in the local frame
(:class:`render.scene.model.Scene`; no GL here).

Inputs
------
- ``scene.toml``: names the mesh, its units and up axis, an optional site, a default camera and
  per-material reflectance (see :func:`load_scene`).
- A bare mesh path (OBJ, glTF/GLB, STL, PLY, Radiance ``.rad``) with ``up`` and ``units``
  arguments. glTF/GLB defaults to ``up="y"`` (the glTF specification says +Y is up), ``.rad`` to
  ``up="z"`` (Radiance's convention); every other format refuses to load without an explicit
  ``up``: the loader never guesses silently. ``units`` defaults to
  metres for every format (stated in the load report's notes).

Y-up inputs are rotated on load as glTF defines them: file +Y is up, file -Z is north, file +X
is east, i.e. ``(x, y, z)_file -> (x, -z, y)_local``.

The files are read by :mod:`render.scene.mesh_readers`; :mod:`render.scene.assembly` validates
the arrays and assembles the Scene (validation in order: finite vertices; face indices in range;
duplicate vertices merged; zero-area faces dropped; winding made consistent and closed components
oriented outward, by :mod:`render.scene.face_winding`).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import tomllib

from render.scene.assembly import build_scene, config_number
from render.scene.mesh_readers import MESH_SUFFIXES, mesh_format, read_mesh_files
from render.scene.model import FILE_TO_LOCAL, UNITS, Camera, Scene, SceneError, Site
from render.scene.rad_tessellation import CHORDAL_ERROR_M

#: Default reflectance of a material that scene.toml does not name [-].
DEFAULT_ALBEDO = 0.5


def _check_units(units: str | None, where: str, key: str = "units") -> float:
    if units not in UNITS:
        raise SceneError(f"{where}: unknown {key} {units!r} (expected one of: {', '.join(UNITS)})")
    return UNITS[units]


def _check_up(up: str | None, where: str, key: str = "up") -> str:
    if not isinstance(up, str) or up.lower() not in FILE_TO_LOCAL:
        raise SceneError(f"{where}: unknown {key} {up!r} (expected 'z' or 'y')")
    return up.lower()


# --------------------------------------------------------------------------- public loaders

def load_scene(path, up: str | None = None, units: str | None = None, skip_instances: bool = False) -> Scene:
    """Load a scene file (``scene.toml``), a folder holding one, or a bare mesh.

    Parameters
    ----------
    path : str or Path
        ``scene.toml``, a folder with a ``scene.toml``, or a mesh (.obj, .gltf, .glb, .stl, .ply).
    up : {'z', 'y'}, optional
        Up axis of a bare mesh (the CLI's ``--up``). Required except for glTF/GLB (default 'y').
        For a scene file it overrides ``mesh.up``.
    units : {'m', 'cm', 'mm', 'ft', 'in'}, optional
        Units of a bare mesh (the CLI's ``--units``); default metres. For a scene file it
        overrides ``mesh.units``.
    skip_instances : bool
        Leave a Radiance scene's octree instances and meshes out, with a note that the daylight is
        overstated, instead of refusing them (the CLI's ``--skip-instances``; scene.toml's
        ``mesh.skip_instances``).

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        Missing or unreadable file, bad TOML, missing or bad keys, bad mesh; the message names
        the file and the key or problem.

    Notes
    -----
    scene.toml layout (coordinates in the mesh's own units and axes, like probe files)::

        name = "courtyard"                 # optional, default: folder name
        [mesh]
        path = "courtyard.obj"             # relative to the scene file; Radiance files may be
                                           # listed, materials first: ["m.mat", "model.rad"]
        units = "m"                        # m, cm, mm, ft, in
        up = "z"                           # z or y
        [site]                             # optional
        latitude = 51.5                    # [°] north positive
        longitude = -0.13                  # [°] east positive
        elevation = 11.0                   # [m], optional (default 0)
        timezone = "Europe/London"
        [camera]                           # optional (default: from the south-east, above)
        position = [40.0, -40.0, 30.0]
        target = [0.0, 0.0, 5.0]
        up = [0.0, 0.0, 1.0]               # optional
        fov_deg = 50.0                     # optional
        [materials]                        # optional; reflectance 0..1 per material name
        default = 0.5
        ground = 0.2
        walls = { reflectance = 0.5 }
    """
    p = Path(path)
    if p.is_dir():
        p = p / "scene.toml"
    if p.suffix.lower() == ".toml":
        return _load_scene_toml(p, up, units, skip_instances)
    where = str(p)
    suffix = mesh_format(p)
    notes: list[str] = []
    if suffix and not p.suffix:
        notes.append("read as a Radiance scene by its content (no file extension)")
    if not p.exists():  # a missing file is reported as such, before any complaint about --up
        if not suffix:
            raise SceneError(f"{where}: no such scene folder or file")
        raise SceneError(f"{where}: mesh file not found")
    if not suffix and p.is_file():
        raise SceneError(f"{where}: no file extension, and the file does not read as a Radiance scene (no line "
                         "'modifier type identifier' of a known type first); give it its format's extension "
                         f"({', '.join(MESH_SUFFIXES)})")
    if up is None:
        if suffix in (".gltf", ".glb"):
            up = "y"
            notes.append("up axis y (glTF default)")
        elif suffix == ".rad":
            up = "z"
            notes.append("up axis z (Radiance's convention)")
        else:
            raise SceneError(f"{where}: the up axis of a bare {suffix or 'mesh'} file is not "
                             "known; give --up z or --up y (in Python: up='z' or 'y'), or use a "
                             "scene.toml with mesh.up; the loader never guesses")
    up_axis = _check_up(up, where, "up axis")
    units_defaulted = units is None
    if units_defaulted:
        units = "m"
        notes.append("units m (default for a bare mesh)")
    scale = _check_units(units, where)
    v, f, g, reflectance, file_notes = read_mesh_files([p], metres_per_unit=scale, skip_instances=skip_instances)
    return build_scene(p.stem, p, v, f, g, unit_scale=scale, up_axis=up_axis,
                  albedo_by_material=reflectance, default_albedo=DEFAULT_ALBEDO, site=None,
                  camera_spec=None, notes=notes + file_notes, where=where, mesh_format=suffix, units_defaulted=units_defaulted)


def _load_scene_toml(p: Path, up: str | None, units: str | None, skip_instances: bool = False) -> Scene:
    where = str(p)
    if not p.exists():
        raise SceneError(f"{where}: scene file not found")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SceneError(f"{where}: cannot read scene file ({exc})") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{where}: invalid TOML ({exc})") from exc
    mesh = data.get("mesh")
    if not isinstance(mesh, dict):
        raise SceneError(f"{where}: missing table [mesh]")
    for key in ("path", "units", "up"):
        if key not in mesh and not (key == "units" and units) and not (key == "up" and up):
            raise SceneError(f"{where}: missing key mesh.{key}")
    listed = mesh["path"] if isinstance(mesh["path"], list) else [mesh["path"]]
    if not listed or not all(isinstance(item, str) for item in listed):
        raise SceneError(f"{where}: mesh.path must be a string (or a list of Radiance files, materials first)")
    up_axis = _check_up(up if up is not None else mesh["up"], where, "mesh.up")
    scale = _check_units(units if units is not None else mesh["units"], where, "mesh.units")
    chordal_error = config_number(mesh.get("chordal_error", CHORDAL_ERROR_M), where, "mesh.chordal_error")
    if not chordal_error > 0.0:
        raise SceneError(f"{where}: mesh.chordal_error must be > 0 m, got {chordal_error:g} m")
    skip = mesh.get("skip_instances", False)
    if not isinstance(skip, bool):
        raise SceneError(f"{where}: mesh.skip_instances must be true or false, got {skip!r}")
    skip_instances = skip_instances or skip
    name = data.get("name", p.parent.name)
    if not isinstance(name, str):
        raise SceneError(f"{where}: name must be a string")

    site = None
    if "site" in data:
        s = data["site"]
        if not isinstance(s, dict):
            raise SceneError(f"{where}: [site] must be a table")
        for key in ("latitude", "longitude", "timezone"):
            if key not in s:
                raise SceneError(f"{where}: missing key site.{key}")
        lat = config_number(s["latitude"], where, "site.latitude")
        lon = config_number(s["longitude"], where, "site.longitude")
        elev = config_number(s.get("elevation", 0.0), where, "site.elevation")
        if not -90.0 <= lat <= 90.0:
            raise SceneError(f"{where}: site.latitude must be in [-90, 90] °, got {lat}")
        if not -180.0 <= lon <= 180.0:
            raise SceneError(f"{where}: site.longitude must be in [-180, 180] °, got {lon}")
        tz = s["timezone"]
        if not isinstance(tz, str) or not tz:
            raise SceneError(f"{where}: site.timezone must be a time zone name, got {tz!r}")
        try:
            from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

            ZoneInfo(tz)
        except ZoneInfoNotFoundError:
            raise SceneError(f"{where}: site.timezone {tz!r} is not a known time zone") from None
        except (ImportError, ValueError):
            pass
        site = Site(lat, lon, elev, tz)

    mats = data.get("materials", {})
    if not isinstance(mats, dict):
        raise SceneError(f"{where}: [materials] must be a table")
    albedo: dict[str, float] = {}
    for mname, val in mats.items():
        key = f"materials.{mname}"
        if isinstance(val, dict):
            if "reflectance" not in val:
                raise SceneError(f"{where}: missing key {key}.reflectance")
            val = val["reflectance"]
            key += ".reflectance"
        r = config_number(val, where, key)
        if not 0.0 <= r <= 1.0:
            raise SceneError(f"{where}: {key} must be in [0, 1], got {r}")
        albedo[mname] = r
    default = albedo.get("default", DEFAULT_ALBEDO)

    cam = data.get("camera")
    if cam is not None and not isinstance(cam, dict):
        raise SceneError(f"{where}: [camera] must be a table")

    mesh_paths = [Path(item) if Path(item).is_absolute() else (p.parent / item).resolve() for item in listed]
    mesh_path = mesh_paths[-1]
    try:
        v, f, g, reflectance, file_notes = read_mesh_files(mesh_paths, chordal_error, scale, skip_instances)
    except SceneError as exc:
        raise SceneError(f"{where}: mesh.path: {exc}") from exc
    return build_scene(name, p, v, f, g, unit_scale=scale, up_axis=up_axis,
                  albedo_by_material={**reflectance, **albedo}, default_albedo=default, site=site,
                  camera_spec=cam, notes=file_notes, where=f"{where} (mesh {mesh_path.name})", mesh_format=mesh_path.suffix)


def scene_from_arrays(vertices, faces, name: str = "arrays", albedo=0.5, *,
                      materials=None, material_names=None, units: str = "m", up: str = "z",
                      site: Site | None = None, camera: Camera | None = None) -> Scene:
    """Build a Scene from arrays, validated like a loaded mesh.

    Parameters
    ----------
    vertices : array_like (V, 3)
        Vertex positions in file coordinates [units], axes per ``up``.
    faces : array_like (F, 3)
        Triangle vertex indices (0-based).
    name : str
        Scene name.
    albedo : float or dict
        One reflectance [-] for every face, or a mapping material name -> reflectance.
    materials : array_like (F,) of int, optional
        Material index of each face into ``material_names``.
    material_names : sequence of str, optional
        Names for ``materials`` (default ``material0``, ``material1``, ...).
    units : str
        File units (m, cm, mm, ft, in).
    up : {'z', 'y'}
        Up axis of ``vertices``.
    site : Site, optional
    camera : Camera, optional
        Default camera in the local frame; default: from the south-east, above.

    Returns
    -------
    Scene
    """
    where = f"<{name}>"
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise SceneError(f"{where}: vertices must have shape (V, 3), got {v.shape}")
    f = np.asarray(faces)
    if f.size and not np.issubdtype(f.dtype, np.integer):
        raise SceneError(f"{where}: face indices must be integers, got {f.dtype}")
    f = f.astype(np.int64).reshape(-1, 3) if f.size else np.zeros((0, 3), dtype=np.int64)
    if materials is None:
        groups = ["default"] * len(f)
    else:
        m = np.asarray(materials, dtype=np.int64).reshape(-1)
        if len(m) != len(f):
            raise SceneError(f"{where}: materials must have one entry per face")
        nm = list(material_names) if material_names is not None else \
            [f"material{i}" for i in range(int(m.max()) + 1 if len(m) else 0)]
        if len(m) and (m.min() < 0 or m.max() >= len(nm)):
            raise SceneError(f"{where}: material index out of range")
        groups = [nm[i] for i in m]
    if isinstance(albedo, dict):
        amap, default = dict(albedo), float(albedo.get("default", DEFAULT_ALBEDO))
    else:
        amap, default = {}, float(albedo)
    for k, r in list(amap.items()) + [("default", default)]:
        if not 0.0 <= r <= 1.0:
            raise SceneError(f"{where}: albedo {k} must be in [0, 1], got {r}")
    scene = build_scene(name, Path(where), v, f, groups, unit_scale=_check_units(units, where),
                   up_axis=_check_up(up, where), albedo_by_material=amap,
                   default_albedo=default, site=site, camera_spec=None, notes=[], where=where)
    return replace(scene, camera=camera) if camera is not None else scene
