"""The ``plyteam`` command: subcommands are modules of :mod:`core.commands`, imported on demand."""

from __future__ import annotations

import argparse
import importlib
import sys

from .commands import COMMANDS
from .errors import PlyteamError


def _available() -> dict[str, object]:
    modules = {}
    for name in COMMANDS:
        try:
            modules[name] = importlib.import_module(f".commands.{name}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__package__}.commands.{name}":
                raise
    return modules


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="plyteam", description="Plan and simulate robot teams laying up CFRP plies."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module in _available().items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except PlyteamError as exc:
        print(f"plyteam {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"plyteam {args.command}: interrupted; no output written", file=sys.stderr)
        return 2
