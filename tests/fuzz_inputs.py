"""Hostile-input generators and the outcome classifier shared by the fuzz test and benchmarks/bench_fuzz.py.

A case is a valid document (a small plybook, its cell, a plan of it) with one to three values replaced at
random places by hostile ones (NaN, infinities, huge and beyond-int64 integers, wrong types, control
characters, deep nesting, paths out of the folder), or a command line with hostile option values. It is
run through the real CLI in-process and classified: ``accepted`` (exit 0 or 1), ``refused`` (exit 2, one
line, no output left), or a defect: ``traceback``, ``multi-line``, ``half-output``, ``over-time``.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import shutil
import time
from pathlib import Path
from typing import Any

from analysis_helpers import rect_ply, write_book
from hypothesis import strategies as st
from plyteam.core.cli.main import main

OUTCOMES = ("accepted", "refused", "traceback", "multi-line", "half-output", "over-time")
DEFECTS = OUTCOMES[2:]
TIME_BOUND_S = 30.0

HOSTILE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, -1, 1, 2**63, -(2**63) - 1, 10**30, 5e-324, 1e300, -1e300, 1e-300, 1e9]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(
        [
            "",
            "\n",
            "A\nB",
            "$\\frac{$",
            "\x00",
            "\ud800",
            "../../../etc/passwd",
            "/dev/zero",
            "/etc/passwd",
            "x" * 300,
            "mm",
            "m",
            "snake",
            "plyteam.plybook/1",
        ]
    ),
    st.lists(st.integers(-5, 5), max_size=4),
    st.lists(st.floats(allow_nan=True), min_size=2, max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
    st.integers(1, 200).map(lambda n: json.loads("[" * n + "]" * n)),
)


def paths_of(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key/index path in a JSON tree (the places a value can be replaced)."""
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += paths_of(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:6]):
            out += paths_of(v, (*prefix, i))
    return out


def replace_at(doc: Any, path: tuple, value: Any) -> Any:
    doc = copy.deepcopy(doc)
    node = doc
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE and isinstance(node, dict):
        del node[path[-1]]
    elif value is _MISSPELL and isinstance(node, dict) and isinstance(path[-1], str):
        # a misspelled key (core.base.validation.known_keys): the value stays, its name changes
        node[path[-1].upper() if path[-1] != path[-1].upper() else path[-1] + "_"] = node.pop(path[-1])
    elif value is _MISSPELL:  # a list element has no key to misspell: the document stays as it is
        pass
    else:
        node[path[-1]] = None if value is _DELETE else value
    return doc


_DELETE = object()
_MISSPELL = object()


class Scale(float):
    """A plausible change: a number of the document multiplied by this factor (deep paths, not refusals)."""


def mutations(base: Any) -> st.SearchStrategy:
    where = st.sampled_from(paths_of(base))
    scale = st.sampled_from([0.0, -1.0, 1e-3, 0.1, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e6]).map(Scale)
    one = st.tuples(where, st.one_of(HOSTILE, st.just(_DELETE), st.just(_MISSPELL), scale, scale))
    return st.lists(one, min_size=1, max_size=3)


def _at(doc: Any, path: tuple) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def mutate(base: Any, changes: list[tuple[tuple, Any]]) -> Any:
    doc = base
    for path, value in changes:
        try:
            if isinstance(value, Scale):
                old = _at(doc, path)
                if not isinstance(old, int | float) or isinstance(old, bool):
                    continue
                value = type(old)(old * float(value)) if isinstance(old, float) else int(old * float(value))
            doc = replace_at(doc, path, value)
        except (KeyError, IndexError, TypeError):  # an earlier change removed the place
            continue
    return doc


def dumps(doc: Any) -> str:
    """JSON as a hostile writer produces it: NaN/Infinity literals and lone surrogates kept."""
    return json.dumps(doc, allow_nan=True)


def base_plybook() -> dict:
    plies = [rect_ply("A", 1, 500, -200, 700, 300, n=60), rect_ply("B", 2, 900, -250, 700, 350, n=60)]
    plies[1]["material"] = "dry"
    return {
        "format": "plyteam.plybook/1",
        "units": "mm",
        "name": "fuzz",
        "cell": "cell.json",
        # with its class, so a plan of it passes the simulation's cloth check and reaches the pose checks
        "materials": {"dry": {"class": "ncf", "air_permeable": True, "areal_weight_gsm": 410}},
        "tool": {
            "shape": {
                "type": "half_cylinder",
                "radius_mm": 1000.0,
                "length_mm": 4000.0,
                "origin_mm": [0.0, 0.0, 800.0],
            }
        },
        "plies": plies,
    }


def setup_folder(folder: Path) -> Path:
    """A fresh folder with the base plybook and its cell; returns the plybook path."""
    if folder.exists():
        shutil.rmtree(folder)
    path = write_book(folder, [])
    path.write_text(dumps(base_plybook()))
    return path


def run(argv: list[str], outputs: list[Path]) -> tuple[str, str, float]:
    """Run the CLI in-process; (outcome, stderr, seconds). ``outputs`` must not exist after a refusal."""
    err = io.StringIO()
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = main([str(a) for a in argv])
            except SystemExit as exc:  # argparse
                code = exc.code if isinstance(exc.code, int) else 2
    except Exception as exc:  # noqa: BLE001 - a traceback is exactly what is counted
        return "traceback", f"{type(exc).__name__}: {exc}"[:300], time.perf_counter() - t0
    wall = time.perf_counter() - t0
    text = err.getvalue()
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("plyteam: warning:")]
    if wall > TIME_BOUND_S:
        return "over-time", text, wall
    if code in (0, 1):
        return "accepted", text, wall
    if len(lines) != 1 or "Traceback" in text:
        return "multi-line", text, wall
    left = [p for p in outputs if p.exists()]
    left += [q for p in outputs if p.parent.exists() for q in p.parent.glob(f".{p.name}.*")]
    if left:
        return "half-output", f"{text.strip()} | left: {left[0]}", wall
    return "refused", text, wall


def plybook_case(folder: Path, changes: list) -> tuple[str, str, float]:
    path = setup_folder(folder)
    path.write_text(dumps(mutate(base_plybook(), changes)))
    out = folder / "out" / "analysis.json"
    return run(["analyze", path, "--out", out, "--quiet"], [out])


def cell_case(folder: Path, changes: list) -> tuple[str, str, float]:
    from plyteam.core.synthetic.books import cell_document

    path = setup_folder(folder)
    (folder / "cell.json").write_text(dumps(mutate(cell_document(4000.0), changes)))
    out = folder / "out" / "analysis.json"
    return run(["analyze", path, "--out", out, "--quiet"], [out])


def make_plan(folder: Path) -> dict:
    """The traditional plan of the base plybook (no Java needed), written into ``folder``."""
    path = setup_folder(folder)
    out = folder / "plan.json"
    outcome, err, _t = run(
        ["plan", "--no-verify", "--no-workspace-model", path, "--approach", "traditional", "--out", out], []
    )
    assert outcome == "accepted", err
    return json.loads(out.read_text())


def plan_case(folder: Path, plan: dict, changes: list) -> tuple[str, str, float]:
    """simulate with ``--max-frames 1``: every check runs, Blender never starts (a valid plan is refused
    by the frame limit alone, which counts as ``accepted``)."""
    path = folder / "fuzzed.plan.json"
    path.write_text(dumps(mutate(plan, changes)))
    video = folder / "out" / "v.avi"
    outcome, err, wall = run(["simulate", path, "--out", video, "--max-frames", "1"], [video])
    if outcome == "refused" and "over the limit of 1;" in err:
        return "accepted", err, wall
    return outcome, err, wall


OPTION_VALUES = st.one_of(
    st.sampled_from(
        [
            "nan",
            "inf",
            "-1",
            "0",
            "1e308",
            "1e-300",
            "",
            "x" * 300,
            "\x01",
            "/dev/full",
            "/proc/self/mem",
            "../..",
            "a\nb",
            "2",
            "60",
        ]
    ),
    st.text(max_size=8),
    st.integers(-(10**6), 10**6).map(str),
)
OPTIONS = {
    "analyze": ["--out", "--plots", "--cell", "--allow-path"],
    "plan": ["--out", "--time-limit", "--gantt", "--pddl", "--cell", "--engine", "--approach"],
    "simulate": [
        "--fps",
        "--time-scale",
        "--samples",
        "--resolution",
        "--max-plies",
        "--frame-start",
        "--frame-end",
        "--max-frames",
        "--cloth-step-ms",
        "--engine",
        "--report",
    ],
}


def options_case(folder: Path, command: str, opts: list[tuple[str, str]]) -> tuple[str, str, float]:
    """A command with hostile option values, run from inside ``folder`` (relative outputs land there)."""
    path = setup_folder(folder)
    argv: list[str] = [command]
    if command == "simulate":
        plan_path = folder / "plan.json"
        argv += [plan_path]
        if not plan_path.exists():
            make_plan(folder)
    else:
        argv += [path]
    if command == "plan":  # not a safety fuzz: no Blender child per case
        argv += ["--no-verify", "--no-workspace-model"]
    flags = dict(opts)
    if command == "plan":
        flags.setdefault("--approach", "traditional")
        if flags.get("--approach") not in ("traditional",):
            flags["--approach"] = "traditional"  # no planner runs in the bounded fuzz: traditional only
        flags.pop("--engine", None)
    if command == "simulate":
        flags["--max-frames"] = "1"  # Blender never starts
    for k, v in flags.items():
        if k == "--out" and command == "plan":
            v = str(folder / "out" / (v.replace("/", "_")[:40] or "p")) + ".json"
        elif k in ("--out", "--plots", "--gantt", "--pddl", "--report") and not v.startswith("/dev"):
            v = str(folder / "out" / (v.replace("/", "_")[:40] or "o"))
        argv += [k, v]
    with contextlib.chdir(folder):  # outputs left at their defaults land in the case's folder
        return run(argv, [])


def finite(x: float) -> bool:
    return math.isfinite(x)
