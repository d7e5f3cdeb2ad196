"""Headless rendering from a ``Settings`` object: shared by the CLI, the GUI's exports and tests."""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from app.settings import Settings
from render.context import create_headless_context
from render.export import write_exr, write_png
from render.false_colour import false_colour, resolve_range, shaded_view, with_legend
from render.renderer import Renderer, RenderResult
from render.scene import Camera
from sky_models.errors import InputError


@dataclass
class SceneInputs:
    """What one render needs, built from the settings: sky model, elements, sun, camera."""

    model: object
    elements: object
    sun: object
    camera: Camera


def build_inputs(settings: Settings, scene, sun_requested: bool | None = None) -> SceneInputs:
    """Sky model, elements, sun and camera of ``settings`` on ``scene``.

    ``sun_requested`` (default: ``settings.sun_requested``): whether a direct sun was asked for;
    without one, a sun lacking a direct normal illuminance is left out (the plan then says "no
    direct sun requested" rather than asking for --sun-illuminance). The scene's ``[site]`` is the
    place for a sun from site and time that names none.
    """
    if settings.sun.source == "site" and (settings.sun.latitude_deg is None or settings.sun.longitude_deg is None) \
            and getattr(scene, "site", None) is not None:
        settings = settings.copy()
        settings.fill_site(scene.site)
    model = settings.sky_model()
    elements = settings.sky_elements(model)
    sun = settings.sun_light(model, requested=sun_requested)
    if model is None:
        if sun is None:
            raise InputError("nothing to render: no sky (--sky none) and no sun with a direct normal illuminance")
        if sun.position.altitude_deg <= 0.0:
            raise InputError(f"nothing to render: no sky (--sky none) and the sun is below the horizon "
                             f"(altitude {sun.position.altitude_deg:.2f}°)")
        if not sun.direct_normal_illuminance:
            raise InputError("nothing to render: no sky (--sky none) and the sun has no direct normal "
                             "illuminance (give --sun-illuminance)")
    if settings.camera is not None:
        c = settings.camera
        camera = Camera(np.asarray(c.position, float), np.asarray(c.target, float), np.asarray(c.up, float), float(c.fov_deg))
    else:
        camera = scene.camera
    return SceneInputs(model, elements, sun, camera)


def explain_plan(plan, settings: Settings, inputs: SceneInputs):
    """Name why the sun pass is skipped where the renderer only knows it got no sun."""
    from render.plan import SkippedPass

    if inputs.sun is not None:
        return plan
    reason = "direct sun disabled (--no-sun)" if not settings.sun.enabled else "no direct sun requested"
    plan.skipped = [SkippedPass(p.name, p.count, reason) if p.name == "sun" else p for p in plan.skipped]
    return plan


IMAGE_FORMATS = ("png", "exr")


def check_output_path(path, formats=IMAGE_FORMATS) -> None:
    """Refuse an output path before any work: unknown format, missing or unwritable directory.

    The directory checks are those ``render.export.atomic_write`` makes (same messages).
    """
    from pathlib import Path

    from render.export import check_target

    suffix = str(path).lower().rsplit(".", 1)[-1] if "." in Path(path).name else ""
    if formats is not None and suffix not in formats:
        raise InputError(f"unknown image format for {path}: use " + " or ".join(f".{f}" for f in formats))
    check_target(Path(path))


def view_images(result: RenderResult, settings: Settings) -> tuple[np.ndarray, np.ndarray]:
    """(display RGB uint8 with legend where false colour, linear RGB float32) of a rendered image."""
    shaded_rgb, linear = shaded_view(result.illuminance, result.albedo, result.mask)
    if settings.display.view == "shaded":
        return shaded_rgb, linear
    fc = resolve_range(settings.false_colour_settings(), result.illuminance, result.mask)
    return with_legend(false_colour(result.illuminance, result.mask, fc), fc), linear


def export_image(path, result: RenderResult, settings: Settings) -> None:
    """PNG (the view with its legend) or EXR (illuminance [lx] + linear RGB + ``mask`` + settings JSON).

    The EXR ``mask`` channel is 1.0 where a pixel sees geometry, 0.0 for the background.
    """
    check_output_path(path)
    suffix = str(path).lower().rsplit(".", 1)[-1]
    display, linear = view_images(result, settings)
    if suffix == "png":
        write_png(path, display, metadata={"skylight_settings": settings.to_json()})
    else:
        mask = np.asarray(result.mask, dtype=np.float32)
        write_exr(path, result.illuminance, linear, settings.to_dict(), extra_channels={"mask": mask})


@contextmanager
def headless_renderer(settings: Settings, scene, ctx=None):
    """A renderer for ``scene`` on ``ctx`` (or on a headless context of its own), released after."""
    own = ctx is None
    ctx = ctx or create_headless_context()
    renderer = Renderer(ctx, scene, settings.render_settings())
    try:
        yield renderer
    finally:
        renderer.release()
        if own:
            ctx.release()


def render_scene_image(settings: Settings, scene, progress=None, cancel=None, ctx=None,
                       sun_requested: bool | None = None) -> RenderResult:
    """One headless render of the settings' view (``sun_requested``: as for ``build_inputs``)."""
    with headless_renderer(settings, scene, ctx) as renderer:
        inputs = build_inputs(settings, scene, sun_requested)
        result = renderer.render_image(inputs.camera, settings.display.width, settings.display.height,
                                       inputs.elements, inputs.sun, settings.render_settings(), progress, cancel)
        explain_plan(result.plan, settings, inputs)
        return result
