"""The ``skylight`` command line: one subcommand per module in ``app.commands``.

Every subcommand module defines ``add_parser(subparsers)`` and ``run(args) -> int``.
Bad input ends with one clear ``skylight: error: ...`` line and a non-zero exit.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# Subcommand name -> module in app.commands (imported lazily so `skylight sky` never loads GL or Qt).
SUBCOMMANDS = {
    "sky": "sky",
    "render": "render",
    "probe": "probe",
    "plan": "plan",
    "gui": "gui",
    "bench": "bench",
    "grid": "grid",
    "df": "df",
}


def _available_commands() -> dict:
    modules = {}
    for name, module_name in SUBCOMMANDS.items():
        try:
            modules[name] = importlib.import_module(f"app.commands.{module_name}")
        except ModuleNotFoundError as exc:  # a subcommand not built yet
            if exc.name != f"app.commands.{module_name}":
                raise
    return modules


class OneLineErrors(argparse.ArgumentParser):
    """An argument error is one line naming the command, and where to read its options."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> tuple[argparse.ArgumentParser, dict]:
    parser = OneLineErrors(
        prog="skylight",
        description="Skylight Studio: skylight illuminance by shadow-map summation with bit decomposition.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    modules = _available_commands()
    for module in modules.values():
        module.add_parser(subparsers)
    return parser, modules


def main(argv: list[str] | None = None) -> int:
    parser, modules = build_parser()
    args, extras = parser.parse_known_args(argv)
    if extras:   # named after the subcommand whose options they are not
        parser.exit(2, f"skylight {args.command}: error: unrecognized arguments: {' '.join(extras)} "
                       f"(see skylight {args.command} --help)\n")
    try:
        if not getattr(args, "verbose", False):
            return int(args.handler(args) or 0)
        from render.stages import recording

        with recording() as log:
            try:
                return int(args.handler(args) or 0)
            finally:
                print("where the time went (--verbose):\n" + log.format(), file=sys.stderr)
    except KeyboardInterrupt:
        print("skylight: cancelled", file=sys.stderr)
        return 130
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"skylight: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
