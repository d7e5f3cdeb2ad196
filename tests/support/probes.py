"""Probe sets of the sample scenes shared by several test modules."""
from __future__ import annotations

import numpy as np

from render.scene import load_probe_points, load_scene

SAMPLES = "sample_scenes"


def courtyard_probes():
    """(scene, points, normals) of the courtyard's probe file: fewer than the sparse-probe limit (16)."""
    scene = load_scene(f"{SAMPLES}/courtyard/scene.toml")
    points, normals = load_probe_points(scene, f"{SAMPLES}/courtyard/probes.csv")
    return scene, points, normals


def courtyard_sensors():
    """More sensors than the sparse-probe limit (16): the court's work plane and two facades."""
    from render.analysis.placement import work_plane_grid

    scene = load_scene(f"{SAMPLES}/courtyard/scene.toml")
    grid = work_plane_grid(scene, 0.8, 2.5)
    points, normals = load_probe_points(scene, f"{SAMPLES}/courtyard/probes.csv")
    return scene, np.vstack([grid.points, points]), np.vstack([grid.normals, normals])
