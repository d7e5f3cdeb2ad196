"""``skylight df SCENE --plane HEIGHT --spacing S [--out DIR]``: daylight factor on a sensor grid.

DF = E / E_unobstructed-horizontal × 100 % under the CIE standard overcast sky (``cie-overcast``, Moon & Spencer) unless
another sky is given with ``--sky``. ``--settings FILE`` (the GUI's JSON settings) gives the
accuracy; its sky is the view's and is not taken (a note says so, as the GUI's Analysis panel
takes the overcast sky too); the denominator is the unobstructed horizontal illuminance of the same
discretised sky, so open ground is exactly 100 %. No reflected light is computed: the value
is the **sky component** of the DF, and the output says so ("daylight factor (sky component
only: no reflected light)"); on a ``--facade`` grid it is the vertical sky component. No sun pass
is run. Prints the statistics (mean, minimum, median, maximum, uniformity min/mean, share at or
above ``--target``, default 2 %); with ``--out DIR`` writes ``df.csv``, ``df.vtp``, ``df.png``
(and ``surfaces.vtp`` with ``--surfaces``). Grid flags as for ``skylight grid``.

The daylight factor is an interior measure: by default a work-plane grid keeps only its indoor
sensors (a ray straight up meets the model, and most horizontal rays meet walls:
render.analysis.outdoor.classify_sensors), drops the others and sensors inside walls, and says how
many ("dropped 34 sensors with open sky above or outside the walls (outdoors); use
--include-outdoor to keep them"). A grid with no indoor sensor (a courtyard, open ground: no roof)
is kept whole, and the output says so. ``--include-outdoor`` keeps every sensor but those inside
closed solids or on a wall (``render.analysis.placement.work_plane_grid``).
"""
from __future__ import annotations

import sys

from app.commands.grid import add_grid_arguments, add_scene_arguments, run_analysis
from app.render_options import add_accuracy_arguments, add_sky_and_scene_defaults, use_analysis_discretisation


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("df", help="daylight factor (sky component) [%%] on a sensor grid under the CIE "
                                              "overcast sky, with statistics, CSV, VTK and a 3D picture")
    add_scene_arguments(parser)
    add_grid_arguments(parser, out_required=False, interior=True)
    add_sky_and_scene_defaults(parser)
    for action in parser._actions:  # --sky is optional here: the CIE overcast sky
        if action.dest == "settings":
            action.help = ("JSON settings file (as saved by the GUI): its accuracy (not its sky, which is the "
                           "view's: the daylight factor takes the CIE overcast sky); flags override it")
        if action.dest == "sky":
            action.help = ("sky model (default cie-overcast: the CIE standard overcast sky, L = L_z (1 + 2 cos Z)/3, "
                           "also with --settings, whose sky is the view's)")
    add_accuracy_arguments(parser)
    use_analysis_discretisation(parser)
    parser.set_defaults(handler=run)


def run(args) -> int:
    if args.sky is None:
        args.sky = "cie-overcast"  # the daylight factor's sky: the CIE standard overcast sky
        if getattr(args, "settings", None):
            from app.settings import Settings

            view = Settings.load(args.settings).sky.model
            if view != "cie-overcast":
                print(f"df: note: the daylight factor takes the CIE standard overcast sky, not the settings file's "
                      f"{view!r} sky (give --sky to choose another)", file=sys.stderr)
    # the daylight factor is a sky-only quantity: no sun pass
    return run_analysis(args, daylight_factor=True, stem="df", with_sun=False)
