"""Headless rendering from a ``Settings`` object: shared by the CLI, the GUI's exports and tests."""
from __future__ import annotations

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


def build_inputs(settings: Settings, scene) -> SceneInputs:
    model = settings.sky_model()
    elements = settings.sky_elements(model)
    sun = settings.sun_light(model)
    if model is None and sun is None:
        raise InputError("nothing to render: no sky (--sky none) and no sun with a direct normal illuminance")
    if settings.camera is not None:
        c = settings.camera
        camera = Camera(np.asarray(c.position, float), np.asarray(c.target, float), np.asarray(c.up, float), float(c.fov_deg))
    else:
        camera = scene.camera
    return SceneInputs(model, elements, sun, camera)


def view_images(result: RenderResult, settings: Settings) -> tuple[np.ndarray, np.ndarray]:
    """(display RGB uint8 with legend where false colour, linear RGB float32) of a rendered image."""
    shaded_rgb, linear = shaded_view(result.illuminance, result.albedo, result.mask)
    if settings.display.view == "shaded":
        return shaded_rgb, linear
    fc = resolve_range(settings.false_colour_settings(), result.illuminance, result.mask)
    return with_legend(false_colour(result.illuminance, result.mask, fc), fc), linear


def export_image(path, result: RenderResult, settings: Settings) -> None:
    """PNG (the view with its legend) or EXR (illuminance [lx] + linear RGB + settings JSON)."""
    suffix = str(path).lower().rsplit(".", 1)[-1]
    display, linear = view_images(result, settings)
    if suffix == "png":
        write_png(path, display, metadata={"skylight_settings": settings.to_json()})
    elif suffix == "exr":
        write_exr(path, result.illuminance, linear, settings.to_dict())
    else:
        raise InputError(f"unknown image format for {path}: use .png or .exr")


def render_scene_image(settings: Settings, scene, progress=None, cancel=None, ctx=None) -> RenderResult:
    """One headless render of the settings' view."""
    own = ctx is None
    ctx = ctx or create_headless_context()
    renderer = Renderer(ctx, scene, settings.render_settings())
    try:
        inputs = build_inputs(settings, scene)
        return renderer.render_image(inputs.camera, settings.display.width, settings.display.height,
                                     inputs.elements, inputs.sun, settings.render_settings(), progress, cancel)
    finally:
        renderer.release()
        if own:
            ctx.release()
