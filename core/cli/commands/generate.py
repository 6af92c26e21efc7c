"""``plyteam generate``: a synthetic plybook (tool, plies, cell) on one of the developable tool shapes."""

from __future__ import annotations

import argparse
from pathlib import Path

from ...base.errors import InputError
from ...geometry.tool_shapes import DrapedShape, ToolShape
from ...inputs.plybook import MAX_PLIES
from ...synthetic.books import write_synthetic_plybook
from . import COMMANDS

HELP = COMMANDS["generate"]
SHAPES = {s.value: s for s in (*ToolShape, *DrapedShape)}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "out_dir", type=Path, metavar="OUT_DIR", help="folder for plybook.json, cell.json, meshes/"
    )
    p.add_argument(
        "--tool",
        choices=list(SHAPES),
        default=ToolShape.HALF_CYLINDER.value,
        help="mould shape (default: half-cylinder); twisted-trough: 4 m female blade-like mould twisted by "
        "60 deg, its 0.5 m courses draped by the kinematic net",
    )
    p.add_argument("--plies", type=int, required=True, metavar="N", help=f"number of plies (1..{MAX_PLIES})")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0): same seed, same plybook")
    p.add_argument(
        "--vertices",
        type=int,
        default=300,
        metavar="N",
        help="mesh vertices per ply (16..20000, default 300)",
    )


def run(args: argparse.Namespace) -> int:
    if not 1 <= args.plies <= MAX_PLIES:
        raise InputError(f"--plies {args.plies}: give a number of plies in 1..{MAX_PLIES}")
    if not 16 <= args.vertices <= 20_000:
        raise InputError(f"--vertices {args.vertices}: give a number of mesh vertices in 16..20000")
    if not 0 <= args.seed < 2**63:
        raise InputError(f"--seed {args.seed}: give a non-negative integer")
    out: Path = args.out_dir
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    shape = SHAPES[args.tool]
    path = write_synthetic_plybook(
        args.plies, out, seed=args.seed, vertices_per_ply=args.vertices, shape=shape
    )
    print(f"{shape.value}: {args.plies} plies (seed {args.seed}) written to {path} with {out / 'cell.json'}")
    return 0
