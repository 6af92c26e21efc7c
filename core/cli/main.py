"""The ``plyteam`` command: subcommands are modules of :mod:`core.cli.commands`, imported on demand.

Every command runs inside one output transaction (:func:`core.base.atomic.transaction`: its files appear
together or not at all) and with the input folders ``--allow-path`` names; library warnings become one
prefixed line each instead of multi-line noise.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import signal
import sys
import warnings

from ..base import atomic, validation
from ..base.errors import InputError, PlyteamError
from .commands import COMMANDS


def _command_module(name: str):
    """Import one subcommand's module (each pulls in its own heavy stack: CP-SAT, trimesh, UP ...)."""
    return importlib.import_module(f".commands.{name}", __package__)


def _chosen(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names: its first word that is not an option (None for ``-h`` or a typo)."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in COMMANDS else None


def add_allow_path(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--allow-path",
        action="append",
        default=[],
        metavar="DIR",
        help="also read inputs (meshes, tool, cell) that resolve inside DIR (repeatable)",
    )


class OneLineParser(argparse.ArgumentParser):
    """Usage mistakes are bad input too: one line and exit 2 (``-h`` still prints the full help)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} -h)\n")


def check_time_limit(args: argparse.Namespace) -> None:
    """``--time-limit`` is a finite number of seconds in 0.1..86400 (argparse takes 'nan' and 'inf')."""
    t = getattr(args, "time_limit", None)
    if t is not None and not (math.isfinite(t) and 0.1 <= t <= 86_400):
        raise InputError(f"--time-limit {t}: must be a number of seconds in 0.1..86400")


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; only the named subcommand's module is imported (``plyteam -h`` imports none).

    Importing all of them took 4 s per call, most of a short command's run.
    """
    chosen = _chosen(sys.argv[1:] if argv is None else argv)
    parser = OneLineParser(prog="plyteam", description="Plan and simulate robot teams laying up CFRP plies.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name != chosen:
            continue
        module = _command_module(name)
        module.add_arguments(p)
        if not any("--allow-path" in a.option_strings for a in p._actions):
            add_allow_path(p)
        p.set_defaults(_run=module.run)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    text = " ".join(str(message).split())
    print(f"plyteam: warning: {text[:300]}", file=sys.stderr)


def quiet_warnings() -> None:
    """numpy/shapely arithmetic warnings are noise (the validation layer refuses their causes); others: one line."""
    warnings.showwarning = _one_line_warning
    warnings.simplefilter("ignore", RuntimeWarning)
    warnings.simplefilter("ignore", DeprecationWarning)


def main(argv: list[str] | None = None) -> int:
    args = build_parser(argv).parse_args(argv)
    quiet_warnings()
    if hasattr(signal, "SIGXFSZ"):  # over the file-size limit: an OSError (EFBIG), not a silent kill
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        check_time_limit(args)
        for key, value in vars(args).items():
            for v in value if isinstance(value, list) else [value]:
                if isinstance(v, str | os.PathLike) and "\x00" in os.fspath(v):
                    raise InputError(f"--{key.replace('_', '-')} {os.fspath(v)!r}: contains a NUL byte")
        with validation.allowed_paths(args.allow_path), atomic.transaction():
            return int(args._run(args) or 0)
    except PlyteamError as exc:
        print(f"plyteam {args.command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"plyteam {args.command}: interrupted; no output written", file=sys.stderr)
        return 2
