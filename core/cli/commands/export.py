"""``plyteam export PLAN --out DIR [--format krl,rosbag,csv] [--force]``: robot programs out of a plan.

Per robot a KUKA KRL ``.src``/``.dat`` pair, a CSV of the timed joint trajectory and a rosbag2 (MCAP)
with every robot's trajectory and gripper events (docs/execution.md). The plan's motion check must be
clean (``checks.motion``); ``--force`` writes anyway with the warning in every file's header. Every
file is written in the command's output transaction: bad input writes nothing.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ...base.errors import InputError
from . import COMMANDS

HELP = COMMANDS["export"]
FORMATS = ("krl", "rosbag", "csv")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan", help="plan JSON")
    p.add_argument("--out", required=True, help="folder for the programs")
    p.add_argument("--format", default="krl,rosbag,csv", help="comma-separated: krl, rosbag, csv")
    p.add_argument("--cell", help="cell JSON to export for (default: the plan's)")
    p.add_argument(
        "--split",
        default="auto",
        choices=("auto", "trip", "none"),
        help="one KRL module a trip: auto (when one file would be over the line budget), trip (always), none",
    )
    p.add_argument(
        "--force", action="store_true", help="write even when the plan's motion check is not clean"
    )


def formats(text: str) -> tuple[str, ...]:
    out = tuple(f.strip().lower() for f in text.split(",") if f.strip())
    bad = [f for f in out if f not in FORMATS]
    if bad or not out:
        raise InputError(
            f"--format {text!r}: unknown format {bad[0] if bad else '(none)'!r} (known: {', '.join(FORMATS)})"
        )
    return out


def run(args: argparse.Namespace) -> int:
    from ...execution import export

    fmts = formats(args.format)
    result = export.export(
        Path(args.plan), Path(args.out), fmts, args.force, Path(args.cell) if args.cell else None, args.split
    )
    for line in result:
        print(line)
    return 0
