"""The god functions of issue 23 stay split: no function of the modules they lived in runs past
:data:`MAX_LINES` lines (signature and docstring included), counted from the source.

``verify_loop`` was 105 lines on main (170 when the issue was filed), ``_team_of_pairs`` of the gripper
enumeration 71 and ``run.plan`` 56 with the verify branch written twice; each stage is now a function of
its own (core/planning/verify.py: plan, check, learn, record, decide, repair, climb; core/analysis/
grippers.py: singles, rim pairs, teams, team of pairs; core/planning/run.py: facts, motion check).
Also kept short: ``repair`` (130 lines: firm graph, spans kept apart, ordering), ``parse_cell`` (162:
one function a part of the cell) and CP-SAT's ``solve`` (126: search, checked schedule, record).
Then the longest left: ``load_layout`` (121 lines: read the three files, check the plybook, robots,
plies, table) and ``analyze`` (110: a ply's measures, what blocks it, its analysis, the graph), and
``simulate_jobs.run`` (170: set up, submit, gather the bakes, checks, renders, record, write) and
``build_ply`` (152: poses, mesh, footprints, conform key, hooks, release, cloth, visibility, rig).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODULES = (
    "core/planning/verify.py",
    "core/analysis/grippers.py",
    "core/planning/run.py",
    "core/planning/repair.py",
    "core/inputs/cell.py",
    "core/planning/cpsat/search.py",
    "core/motion/layout.py",
    "core/analysis/analyze.py",
    "core/cli/commands/simulate_jobs.py",
    "plyteam_addon/sim/plies.py",
)
MAX_LINES = 65


def _lengths(source: str) -> dict[str, int]:
    """Every function's (and method's) length in lines, by name."""
    return {
        n.name: n.end_lineno - n.lineno + 1
        for n in ast.walk(ast.parse(source))
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
    }


def test_the_counter_counts_signature_body_and_docstring():
    src = 'def f(\n    a,\n):\n    """Doc\n    more."""\n    return a\n\n\ndef g():\n    pass\n'
    assert _lengths(src) == {"f": 6, "g": 2}


def test_no_function_of_the_split_modules_is_long():
    long = {
        f"{m}:{name}": n
        for m in MODULES
        for name, n in _lengths((ROOT / m).read_text(encoding="utf-8")).items()
        if n > MAX_LINES
    }
    assert long == {}
