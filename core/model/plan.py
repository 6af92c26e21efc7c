"""The ``plyteam.plan/2`` JSON: the only contract between the core and the Blender layer.

Version 2 adds two plies per trip (a place's ``from_ply``: it starts at that ply's drop); a version 1
document is a version 2 document without such places and is still read (:data:`READABLE`).

:func:`plan_document` turns a checked :class:`~core.model.schedule.Schedule` into the document,
:func:`write_plan` validates it against ``schemas/plan.schema.json`` and writes it atomically,
:func:`load_plan` reads one back (schema version and structure checked, clear errors).
"""

from __future__ import annotations

import json
import os
from functools import cache
from pathlib import Path
from typing import Any

from ..base import atomic, validation
from ..base.errors import InputError, PlanningError
from ..checks.schedule_check import check_schedule
from .instance import Instance
from .kinds import ActionKind
from .schedule import Action, Schedule

SCHEMA_ID = "plyteam.plan/2"
#: versions :func:`load_plan` reads; version 1 has no two-ply trips
READABLE = ("plyteam.plan/1", SCHEMA_ID)
SCHEMA_FILE = Path(__file__).with_name("schemas") / "plan.schema.json"


@cache
def default_plan_name(plybook: str | os.PathLike[str], approach: str) -> str:
    """``<plybook>.<approach>.plan.json``: the plan file name of every entry point that is not told one
    (``plyteam plan`` in the working folder, the add-on and the batch script beside their inputs)."""
    return f"{Path(plybook).stem}.{approach}.plan.json"


def schema() -> dict[str, Any]:
    return json.loads(SCHEMA_FILE.read_text(encoding="utf-8"))


def _rel(path: str | os.PathLike[str] | None, base: Path) -> str | None:
    if path is None:
        return None
    path = Path(path).resolve()
    try:
        return os.path.relpath(path, base.resolve())
    except ValueError:  # other drive
        return str(path)


def _placed_axis(instance: Instance, ply: str, robot: str, placed: dict[str, int]) -> float | None:
    """Where ``robot``'s carriage stands at the drop of ``ply`` (placed with option ``placed[ply]``)."""
    return instance.option(ply, placed[ply]).axis_of(robot) if ply in placed else None


def _action_json(
    instance: Instance, a: Action, table_axis: dict[str, float | None], placed: dict[str, int] | None = None
) -> dict[str, Any]:
    placed = placed or {}
    out: dict[str, Any] = {
        "kind": a.kind,
        "ply": a.ply,
        "option": a.option,
        "robots": list(a.robots),
        "grippers": list(a.grippers),
        "start_s": round(a.start_s, 6),
        "end_s": round(a.end_s, 6),
    }
    if a.from_ply is not None:
        out["from_ply"] = a.from_ply
    if a.ply is None or a.option is None:
        return out
    opt = instance.option(a.ply, a.option)
    axis = {}
    for r in a.robots:
        at_tool = opt.axis_of(r)
        at_table = table_axis.get(r)
        if at_tool is None or at_table is None:
            continue
        frm, to = {"pick": (at_table, at_table), "place": (at_table, at_tool), "return": (at_tool, at_table)}[
            a.kind
        ]
        if a.kind is ActionKind.PLACE and a.from_ply is not None:
            frm = _placed_axis(instance, a.from_ply, r, placed) or frm
        axis[r] = {"from_mm": round(frm, 3), "to_mm": round(to, 3)}
    if axis:
        out["axis"] = axis
    if a.kind is ActionKind.PICK and opt.grips:
        out["grips"] = [dict(p) for p in opt.grips]
    if a.kind is ActionKind.PLACE and opt.drops:
        out["drops"] = [dict(p) for p in opt.drops]
    return out


def plan_document(
    instance: Instance,
    schedule: Schedule,
    *,
    plan_path: str | os.PathLike[str],
    plybook_path: str | os.PathLike[str] | None = None,
    cell_path: str | os.PathLike[str] | None = None,
    baseline_makespan_s: float | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The plan document; raises :class:`PlanningError` if the schedule fails the independent check."""
    problems = check_schedule(instance, schedule)
    if problems:
        raise PlanningError(
            f"{schedule.approach} schedule failed the check: {problems[0]}"
            + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else "")
        )
    base = Path(plan_path).resolve().parent
    table_axis = {r: instance.table_axis_of(r) for r in instance.robots}
    sched = schedule.sorted()
    makespan = sched.makespan_s
    placed = {
        a.ply: a.option
        for a in sched.actions
        if a.kind is ActionKind.PLACE and a.ply and a.option is not None
    }
    doc: dict[str, Any] = {
        "schema": SCHEMA_ID,
        "name": instance.name,
        "approach": schedule.approach,
        "plybook": _rel(plybook_path, base),
        "cell": _rel(cell_path, base),
        "makespan_s": round(makespan, 6),
        "robots": list(instance.robots),
        "plies": list(instance.plies),
        "precedence": [list(p) for p in instance.precedence],
        "assignment": {ply: idx for ply, idx in sched.chosen_options().items()},
        "actions": [_action_json(instance, a, table_axis, placed) for a in sched.actions],
        "planner": {k: v for k, v in schedule.planner.items()},
    }
    if baseline_makespan_s:
        doc["baseline"] = {
            "approach": "traditional",
            "makespan_s": round(baseline_makespan_s, 6),
            "ratio": round(makespan / baseline_makespan_s, 6),
        }
    if extra:
        doc.update(extra)
    return doc


def validate(doc: dict[str, Any], source: str = "plan") -> None:
    """Raise :class:`InputError` naming ``source`` if ``doc`` is not a valid plan (version 1 or 2)."""
    import jsonschema

    if not isinstance(doc, dict):
        raise InputError(f"{source}: not a JSON object")
    if doc.get("schema") not in READABLE:
        raise InputError(
            f"{source}: schema is {doc.get('schema')!r}, expected {' or '.join(repr(v) for v in READABLE)}"
        )
    try:
        jsonschema.validate(doc, schema())
    except jsonschema.ValidationError as exc:
        where = "/".join(str(p) for p in exc.absolute_path) or "(top level)"
        raise InputError(f"{source}: invalid plan at {where}: {exc.message}") from None


def write_plan(path: str | os.PathLike[str], doc: dict[str, Any]) -> None:
    validate(doc, str(path))
    atomic.write_json(path, doc)


def load_plan(path: str | os.PathLike[str]) -> dict[str, Any]:
    path = validation.check_path_text(path, "plan")
    if not path.exists():
        raise InputError(f"{path}: no such plan file")
    doc = validation.read_json(path, "plan")
    validate(doc, str(path))
    return doc


def resolve(doc: dict[str, Any], plan_path: str | os.PathLike[str], key: str) -> Path | None:
    """Absolute path of the plan's ``plybook`` or ``cell`` entry (stored relative to the plan file)."""
    value = doc.get(key)
    if value is None:
        return None
    p = Path(value)
    return p if p.is_absolute() else (Path(plan_path).resolve().parent / p).resolve()


def schedule_of(doc: dict[str, Any]) -> Schedule:
    """The :class:`Schedule` a schema-valid plan document describes (for the independent check)."""
    actions = tuple(
        Action(
            a["kind"],
            a["ply"],
            tuple(a["robots"]),
            tuple(a["grippers"]),
            float(a["start_s"]),
            float(a["end_s"]),
            a.get("option"),
            a.get("from_ply"),
        )
        for a in doc["actions"]
    )
    return Schedule(str(doc["approach"]), actions, planner=dict(doc["planner"]))


def intrinsic_problems(doc: dict[str, Any]) -> list[str]:
    """Rules a plan must keep on its own: times, one robot lane at a time, each ply picked and placed once."""
    problems: list[str] = []
    robots, plies = set(doc["robots"]), set(doc["plies"])
    picks: dict[str, dict[str, Any]] = {}
    places: dict[str, dict[str, Any]] = {}
    lanes: dict[str, list[dict[str, Any]]] = {r: [] for r in robots}
    for k, a in enumerate(doc["actions"]):
        where = f"actions[{k}] ({a['kind']} {a['ply']})"
        if not (0 <= a["start_s"] <= a["end_s"] <= validation.MAX_TIME_S * 365):
            problems.append(f"{where}: times {a['start_s']}..{a['end_s']} s do not run forwards from 0")
        unknown = [r for r in a["robots"] if r not in robots]
        if unknown:
            problems.append(f"{where}: robot {unknown[0]} is not one of the plan's robots")
            continue
        if a["ply"] is None or a["ply"] not in plies:
            problems.append(f"{where}: ply {a['ply']!r} is not one of the plan's plies")
            continue
        if a["kind"] in ("pick", "place"):
            seen = picks if a["kind"] == "pick" else places
            if a["ply"] in seen:
                problems.append(f"{where}: ply {a['ply']} is {a['kind']}ed twice")
            seen[a["ply"]] = a
        for r in a["robots"]:
            lanes[r].append(a)
    for ply, pl in places.items():
        if ply not in picks or pl["start_s"] < picks[ply]["end_s"] - 1e-6:
            problems.append(f"ply {ply} is placed before it is picked")
    for robot, lane in lanes.items():
        lane.sort(key=lambda a: (a["start_s"], a["end_s"]))
        for prev, nxt in zip(lane, lane[1:], strict=False):
            if nxt["start_s"] < prev["end_s"] - 1e-6:
                problems.append(
                    f"{robot}: {nxt['kind']} {nxt['ply']} at {nxt['start_s']} s overlaps "
                    f"{prev['kind']} {prev['ply']} ending at {prev['end_s']} s"
                )
                break
    for before, after in doc["precedence"]:
        if before in places and after in places and places[after]["start_s"] < places[before]["end_s"] - 1e-6:
            problems.append(f"precedence: {after} is placed before {before} is down")
    end = max((a["end_s"] for a in doc["actions"]), default=0.0)
    if abs(end - doc["makespan_s"]) > 1e-3:
        problems.append(f"makespan_s {doc['makespan_s']} is not the end of the last action ({end:.6g} s)")
    return problems
