"""Rendering of skylight illuminance: the scene, the GPU passes, analysis and output.

Subpackages (docs/design.md §5), each importing only those listed before it:

- ``render.scene``: the scene model, its loaders (OBJ, glTF, STL, PLY, Radiance) and probe files; no GL.
- ``render.plan``: the effect plan of a request (the passes it runs and skips, with reasons).
- ``render.output``: false colour, legend, caption, PNG/EXR/CSV export; no GL.
- ``render.gpu``: everything on a moderngl context: receivers, occluders, shadow maps, the
  per-element visibility, the four summations, edge refinement, kept sums, the ``Renderer`` facade.
- ``render.analysis``: sensor grids, statistics, grid files and pictures (through the public
  ``Renderer`` API only).
- ``render.validation``: the benchmark, the Radiance side by side and the CPU ray cast; nothing
  else in ``render`` imports it.
"""
