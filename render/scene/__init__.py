"""The scene: its model (triangles in the local frame, site, camera), loaders and probe files.

No GL here (docs/design.md §4, §5). ``from render.scene import load_scene`` is the usual entry.
"""
from render.scene.loading import load_scene, scene_from_arrays
from render.scene.mesh_readers import MESH_SUFFIXES
from render.scene.model import UNITS, Camera, LoadReport, Scene, SceneError, Site
from render.scene.probe_files import load_probe_points, read_probe_table

__all__ = ["SceneError", "Camera", "Site", "LoadReport", "Scene", "UNITS", "MESH_SUFFIXES", "load_scene",
           "scene_from_arrays", "load_probe_points", "read_probe_table"]
