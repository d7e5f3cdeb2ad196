"""``skylight gui [SCENE]``: the interactive daylight preview (Qt main window).

``skylight gui SCENE --settings FILE --screenshot OUT.png --quit`` renders once with those
settings, writes the file (the same ``export_image`` as ``skylight render``) and exits.
"""
from __future__ import annotations

import sys


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("gui", help="interactive daylight preview with live controls")
    parser.add_argument("scene", nargs="?", metavar="SCENE", help="scene.toml, a folder holding one, or a bare mesh "
                        "(default: the courtyard sample)")
    parser.add_argument("--settings", metavar="FILE", help="JSON settings file to start from")
    parser.add_argument("--fresh", action="store_true", help="ignore the settings remembered from the last session")
    parser.add_argument("--screenshot", metavar="OUT", help="after the first complete render, write OUT (.png view "
                        "with legend, or .exr illuminance)")
    parser.add_argument("--window-shot", metavar="OUT.png", help="after the first complete render, grab the whole "
                        "window into OUT.png (for documentation)")
    parser.add_argument("--view", choices=("falsecolor", "shaded"), help="start with this view (overrides the settings)")
    parser.add_argument("--quit", action="store_true", help="quit after the screenshot (scripted checks)")
    parser.add_argument("--size", metavar="WxH", default="1280x800", help="window size [px] (default 1280x800)")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from PySide6.QtCore import QSettings, QTimer

    from app.gui import GuiApp, ensure_application
    from app.settings import Settings

    qt_app = ensure_application()
    store = QSettings()
    if args.settings:
        settings = Settings.load(args.settings)
    else:
        settings = (None if args.fresh or args.quit else GuiApp.stored_settings(store)) or Settings()
    if args.view:
        settings.display.view = args.view
    gui = GuiApp(settings, args.scene, store=store)
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size must be WIDTHxHEIGHT, got {args.size!r}") from None
    gui.show()
    gui.window.resize(w, h)
    status = {"code": 0}

    def after_render(result, coarse) -> None:
        if coarse or gui.rendered_generation != gui.generation:
            return
        gui.on_rendered.remove(after_render)
        if args.screenshot and not gui.export(args.screenshot):
            print(f"skylight: error: {gui.window.last_error}", file=sys.stderr)
            status["code"] = 2
        if args.window_shot:
            QTimer.singleShot(200, lambda: shot_window())
        elif args.quit:
            QTimer.singleShot(0, qt_app.quit)

    def shot_window() -> None:
        qt_app.processEvents()
        image = gui.window.grab()
        if not image.save(args.window_shot):
            print(f"skylight: error: cannot write {args.window_shot}", file=sys.stderr)
            status["code"] = 2
        if args.quit:
            qt_app.quit()

    if args.screenshot or args.window_shot:
        gui.on_rendered.append(after_render)
    if args.quit:
        def give_up() -> None:
            print(f"skylight: error: no complete render ({gui.window.last_error or 'timed out'})", file=sys.stderr)
            status["code"] = 2
            qt_app.quit()

        def check_failed() -> None:
            if gui.window.last_error and not gui.busy:
                give_up()
            elif qt_app is not None:
                QTimer.singleShot(500, check_failed)

        QTimer.singleShot(2000, check_failed)
    qt_app.exec()
    gui.close()
    return status["code"]
