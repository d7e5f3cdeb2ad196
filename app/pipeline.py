"""Headless rendering from a ``Settings`` object: shared by the CLI, the GUI's exports and tests."""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from app.settings import Settings
from render.gpu.context import create_headless_context
from render.gpu.renderer import Renderer, RenderResult
from render.output.caption import with_caption
from render.output.colour_scale import resolve_range
from render.output.false_colour import false_colour
from render.output.image_files import write_exr, write_png
from render.output.legend import with_legend
from render.output.shaded_view import shaded_view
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

    The directory checks are those ``render.output.atomic_files.atomic_write`` makes (same messages).
    """
    from pathlib import Path

    from render.output.atomic_files import check_target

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


def _degrees(value: float) -> str:
    return f"{value:.2f}°"


def where_and_when(time: str | None, latitude: float | None, longitude: float | None) -> str:
    """The time and place a sun came from, the parts known, for a caption: e.g. `` at
    2026-06-21T12:00+01:00, latitude 55.6761°, longitude 12.5683°``; "" for none."""
    text = f" at {time}" if time else ""
    if latitude is not None and longitude is not None:
        text += f", latitude {float(latitude):.4f}°, longitude {float(longitude):.4f}°"
    return text


def settings_where(settings: Settings, site=None) -> str:
    """``where_and_when`` of the settings' sun where it comes from a place and time (else ""); ``site``
    (a scene's ``Site``) supplies a place the settings leave out."""
    sun = settings.sun
    if sun.source != "site":
        return ""
    lat, lon = sun.latitude_deg, sun.longitude_deg
    if (lat is None or lon is None) and site is not None:
        lat, lon = site.latitude_deg, site.longitude_deg
    return where_and_when(sun.local_time, lat, lon)


def sun_caption(position, direct_normal_lux: float | None, drawn: bool, model, where: str = "") -> str:
    """The caption's line on the sun: its position (``where``: the time and place it came from) and
    whether its direct light was drawn, with its direct normal illuminance [lx]; a sun given but
    below the horizon says so; "no direct sun" where neither the picture nor its sky (``model``,
    or None) has a sun."""
    from sky_models.registry import sky_depends_on_sun

    sky_follows_sun = model is not None and sky_depends_on_sun(model.name, model.parameters)
    if position is None or not (drawn or sky_follows_sun or direct_normal_lux):
        return "no direct sun"
    text = (f"sun: altitude {_degrees(position.altitude_deg)}, azimuth {_degrees(position.azimuth_deg)} "
            f"(clockwise from north){where}")
    if drawn:
        return text + f"; direct sun drawn, direct normal illuminance {direct_normal_lux:.6g} lx"
    if direct_normal_lux and position.altitude_deg <= 0.0:
        return text + "; below the horizon: no direct sun"
    return text + "; no direct sun"


def mode_label(mode: str, slices: int, bits: int) -> str:
    """The mode's name, with the slices for ``bits``: e.g. ``bits (8 slices of 2 bits)``."""
    return mode + (f" ({slices} slices of {bits // max(1, slices)} bits)" if mode == "bits" else "")


def _settings_sun(settings: Settings, model):
    """(position, direct normal illuminance [lx] or None, time-and-place text) of the settings' sun,
    the position None where the settings cannot give one."""
    try:
        light = settings.sun_light(model, requested=True)
        position = light.position if light is not None else settings.sun_position()
    except InputError:
        return None, None, ""
    lux = light.direct_normal_illuminance if light is not None else None
    return position, lux, settings_where(settings)


def caption_lines(settings: Settings, result: RenderResult | None = None, scene_name: str | None = None) -> list[str]:
    """What an exported picture shows, for the band under it (``with_caption``): the scene and the
    quantity with its scale; the sky and its parameters; the sun (``sun_caption``; drawn where
    ``result``'s plan ran its sun pass); the accumulation mode and discretisation."""
    from app.sky_options import describe_sky

    display, acc = settings.display, settings.accuracy
    if display.view == "shaded":
        view = "shaded view (grey Lambertian surfaces, tone-mapped)"
    else:
        view = f"illuminance [lx], {'logarithmic' if display.log else 'linear'} scale" + (
            f", {display.contours} contour levels" if display.contours else "")
    lines = [f"{scene_name}: {view}" if scene_name else view]
    model = settings.sky_model()
    lines.append(describe_sky(model)[0] if model is not None else "sky: none (direct sun only)")
    drawn = result is not None and result.plan.includes("sun")
    position, lux, where = _settings_sun(settings, model)
    lines.append(sun_caption(position, lux, drawn, model, where))
    elements = (f", sky elements Δθ\u00a0{acc.dtheta_deg:g}° × Δφ\u00a0{acc.dphi_deg:g}°"   # no break
                if model is not None else "")                                                          # in "Δθ 5°"
    lines.append(f"accumulation: {mode_label(acc.mode, acc.slices, acc.bits)}{elements}, "
                 f"shadow maps {acc.shadow_resolution}² texels")
    return lines


def sky_label(model, dtheta_deg: float, dphi_deg: float) -> str:
    """The sky and its Δ in a line (``describe_sky``), e.g. ``cie-overcast (diffuse_illuminance 10000 lx),
    Δθ 5° × Δφ 5°``, or ``none``."""
    from app.sky_options import describe_sky

    if model is None:
        return "none"
    return f"{describe_sky(model)[0].removeprefix('sky: ')}, Δθ {dtheta_deg:g}° × Δφ {dphi_deg:g}°"


def picture_caption(scene, grid, sky: str, model, sun, drawn: bool, settings, refined, where: str = "") -> list[str]:
    """The lines under a grid or df picture: the scene and grid, the sky and Δ (``sky_label``), the sun
    (``sun_caption``: ``sun`` the direct sun asked for or None, ``drawn`` whether its pass ran; the
    sky model's own sun gives the position a sky follows), the accumulation and the edge refinement."""
    lines = [f"{scene.name}: {grid.describe()}", f"sky: {sky}"]
    own = getattr(model, "sun", None)
    position = sun.position if sun is not None else (own.position if own is not None else None)
    lux = sun.direct_normal_illuminance if sun is not None else None
    lines.append(sun_caption(position, lux, drawn, model, where))
    levels = 0 if refined is None else len(refined)
    lines.append(f"accumulation: {mode_label(settings.mode, settings.slices, settings.bits)}, shadow maps "
                 f"{settings.shadow_resolution}² texels; edge refinement: "
                 + (f"{levels} level" + ("" if levels == 1 else "s") if levels else "off"))
    return lines


def export_image(path, result: RenderResult, settings: Settings, scene_name: str | None = None) -> None:
    """PNG (the view with its legend and, unless ``display.caption`` is off, a caption band saying
    what it shows: ``caption_lines``) or EXR (illuminance [lx] + linear RGB + ``mask`` + settings JSON).

    The EXR ``mask`` channel is 1.0 where a pixel sees geometry, 0.0 for the background.
    """
    check_output_path(path)
    suffix = str(path).lower().rsplit(".", 1)[-1]
    display, linear = view_images(result, settings)
    if suffix == "png":
        lines = caption_lines(settings, result, scene_name) if settings.display.caption else []
        write_png(path, with_caption(display, lines),
                  metadata={"skylight_settings": settings.to_json(), "skylight_caption": "\n".join(lines)})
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
