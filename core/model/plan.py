"""The ``plyteam.plan/2`` document: the only contract between the core and the Blender layer.

Version 2 adds two plies per trip (a place's ``from_ply``: it starts at that ply's drop); a version 1
document is a version 2 document without such places and is still read (:data:`READABLE`).

The document is typed (:class:`Plan` and its parts, frozen, with :class:`~core.model.kinds.ActionKind`
and :class:`~core.model.kinds.MotionOutcome`) and crosses JSON in one place each way:
:meth:`Plan.from_json` (of a schema-valid document; :func:`read_plan` loads, validates and types a file)
and :meth:`Plan.to_json` (:func:`plan_document` builds a checked schedule's document through it,
:func:`write_plan` validates against ``schemas/plan.schema.json`` and writes atomically). Keys the
types do not name (a planner's own facts, a future check) are kept as they came, so a plan read and
dumped again is the plan that was written.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from functools import cache
from pathlib import Path
from typing import Any

from ..base import atomic, validation
from ..base.errors import InputError, PlanningError
from ..checks.schedule_check import check_schedule
from .instance import Instance
from .kinds import ActionKind, MotionOutcome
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


def _vec(v: Iterable[float]) -> tuple[float, ...]:
    return tuple(v)


@dataclass(frozen=True)
class Grip:
    """Where a gripper takes a ply on the table (a pick's pose): world mm, unit vectors, flat-pattern uv."""

    gripper: str
    uv_mm: tuple[float, ...]
    angle_deg: float
    position_mm: tuple[float, ...]
    normal: tuple[float, ...]
    direction: tuple[float, ...]
    #: not written by the planner (a grip on the table is flat); a plan edited by hand may carry one,
    #: held in range before the simulation (core.checks.plan_poses); None: none given
    bend_radius_mm: float | None = None

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Grip:
        return cls(
            d["gripper"],
            _vec(d["uv_mm"]),
            d["angle_deg"],
            _vec(d["position_mm"]),
            _vec(d["normal"]),
            _vec(d["direction"]),
            d.get("bend_radius_mm"),
        )

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "gripper": self.gripper,
            "uv_mm": list(self.uv_mm),
            "angle_deg": self.angle_deg,
            "position_mm": list(self.position_mm),
            "normal": list(self.normal),
            "direction": list(self.direction),
        }
        if self.bend_radius_mm is not None:
            out["bend_radius_mm"] = self.bend_radius_mm
        return out


@dataclass(frozen=True)
class Drop:
    """Where a gripper lays a ply on the tool (a place's pose); ``bend_radius_mm`` None: the pad stays flat."""

    gripper: str
    position_mm: tuple[float, ...]
    normal: tuple[float, ...]
    direction: tuple[float, ...]
    uv_mm: tuple[float, ...] | None = None
    bend_radius_mm: float | None = None
    #: not written by the planner (a drop's direction says it); a plan edited by hand may carry one,
    #: held in range before the simulation (core.checks.plan_poses); None: none given
    angle_deg: float | None = None

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Drop:
        uv = d.get("uv_mm")
        return cls(
            d["gripper"],
            _vec(d["position_mm"]),
            _vec(d["normal"]),
            _vec(d["direction"]),
            None if uv is None else _vec(uv),
            d.get("bend_radius_mm"),
            d.get("angle_deg"),
        )

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"gripper": self.gripper}
        if self.uv_mm is not None:
            out["uv_mm"] = list(self.uv_mm)
        if self.angle_deg is not None:
            out["angle_deg"] = self.angle_deg
        out |= {"position_mm": list(self.position_mm), "normal": list(self.normal)}
        out |= {"direction": list(self.direction), "bend_radius_mm": self.bend_radius_mm}
        return out


#: a pick's or a place's pose
Pose = Grip | Drop


@dataclass(frozen=True)
class AxisMove:
    """A robot's carriage on its linear axis over an action, mm."""

    from_mm: float
    to_mm: float


@dataclass(frozen=True, eq=False)
class PlanAction(Action):
    """One timed action of the plan: the schedule's :class:`Action` (``from_ply``: plyteam.plan/2, places
    only) with its poses; a pick carries its ``grips``, a place its ``drops`` (one per gripper, left out
    when the instance had no poses) and each its robots' carriage moves (``axis``). Compared by identity
    (``axis`` is a dict), as before it derived from Action."""

    axis: Mapping[str, AxisMove] = field(default_factory=dict)
    grips: tuple[Grip, ...] = ()
    drops: tuple[Drop, ...] = ()

    __eq__ = object.__eq__
    __hash__ = object.__hash__

    @property
    def poses(self) -> tuple[Pose, ...]:
        """A pick's grips, a place's drops (a return has none)."""
        return (
            self.grips
            if self.kind is ActionKind.PICK
            else self.drops
            if self.kind is ActionKind.PLACE
            else ()
        )

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> PlanAction:
        axis = {r: AxisMove(ax["from_mm"], ax["to_mm"]) for r, ax in (d.get("axis") or {}).items()}
        return cls(
            d["kind"],
            d["ply"],
            tuple(d["robots"]),
            tuple(d["grippers"]),
            d["start_s"],
            d["end_s"],
            d.get("option"),
            d.get("from_ply"),
            axis,
            tuple(Grip.from_json(g) for g in d.get("grips") or ()),
            tuple(Drop.from_json(p) for p in d.get("drops") or ()),
        )

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "kind": str(self.kind),
            "ply": self.ply,
            "option": self.option,
            "robots": list(self.robots),
            "grippers": list(self.grippers),
            "start_s": self.start_s,
            "end_s": self.end_s,
        }
        if self.from_ply is not None:
            out["from_ply"] = self.from_ply
        if self.axis:
            out["axis"] = {r: {"from_mm": ax.from_mm, "to_mm": ax.to_mm} for r, ax in self.axis.items()}
        if self.grips:
            out["grips"] = [g.to_json() for g in self.grips]
        if self.drops:
            out["drops"] = [p.to_json() for p in self.drops]
        return out

    def schedule_action(self) -> Action:
        return Action(
            self.kind,
            self.ply,
            self.robots,
            self.grippers,
            float(self.start_s),
            float(self.end_s),
            self.option,
            self.from_ply,
        )


@dataclass(frozen=True, eq=False)
class Planner:
    """Who planned and how it went; ``facts`` holds everything else the planner said, as it said it
    (bounds, gap, validated_by, the verify loop's record, engine-specific settings)."""

    #: None only in a schedule's document before the planner's facts are added (never in a valid plan)
    engine: str | None = None
    status: str | None = None
    wall_s: float | None = None
    facts: Mapping[str, Any] = field(default_factory=dict)

    @property
    def lower_bound_s(self) -> float | None:
        return self.facts.get("lower_bound_s")

    @property
    def gap(self) -> float | None:
        return self.facts.get("gap")

    @property
    def validated_by(self) -> tuple[str, ...]:
        return tuple(self.facts.get("validated_by", ()))

    @property
    def verify(self) -> Mapping[str, Any] | None:
        """``plan --verify``'s record of its loop (schema ``$defs/verify``), None: not verified."""
        return self.facts.get("verify")

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Planner:
        facts = {k: v for k, v in d.items() if k not in _PLANNER_KEYS}
        return cls(d.get("engine"), d.get("status"), d.get("wall_s"), facts)

    def to_json(self) -> dict[str, Any]:
        named = {"engine": self.engine, "status": self.status, "wall_s": self.wall_s}
        return {k: v for k, v in named.items() if v is not None} | dict(self.facts)


_PLANNER_KEYS = ("engine", "status", "wall_s")


@dataclass(frozen=True)
class Baseline:
    """The traditional plan this one is compared with."""

    approach: str
    makespan_s: float
    ratio: float


@dataclass(frozen=True)
class MotionCheck:
    """The robots' motion: ``verified`` only when ``plan --verify``'s motion check ran and ended clean."""

    verified: bool
    outcome: MotionOutcome
    collisions: int | None
    #: why the check did not run (``--no-verify``, no bpy), or the first self contact or joint-limit
    #: finding it left (unresolved: its ply has no other option); None when it ran and left none
    reason: str | None = None
    #: the last plan's self contacts and joint range/speed findings left (None: none left, or not run)
    self_contacts: int | None = None
    limits: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "outcome", MotionOutcome(self.outcome))

    @classmethod
    def from_json(cls, m: Mapping[str, Any]) -> MotionCheck:
        return cls(
            m["verified"],
            m["outcome"],
            m["collisions"],
            m.get("reason"),
            m.get("self_contacts"),
            m.get("limits"),
        )

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"verified": self.verified, "outcome": str(self.outcome)}
        out["collisions"] = self.collisions
        for key in ("self_contacts", "limits", "reason"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out


@dataclass(frozen=True)
class SafetyCheck:
    """Whether a cell owner may run the plan: ``verified`` only with the workspace model applied *and*
    the motion check clean; ``not_verified`` says what is missing, one line each."""

    verified: bool
    workspace_model: bool
    motion: bool
    not_verified: tuple[str, ...] = ()

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> SafetyCheck:
        return cls(d["verified"], d["workspace_model"], d["motion"], tuple(d["not_verified"]))

    def to_json(self) -> dict[str, Any]:
        return {
            "verified": self.verified,
            "workspace_model": self.workspace_model,
            "motion": self.motion,
            "not_verified": list(self.not_verified),
        }


_CHECK_KEYS = ("schedule", "spatial_conflicts", "motion", "safety")


@dataclass(frozen=True, eq=False)
class Checks:
    """What the planner checked: the schedule check, the spatial conflicts, the robots' motion and the
    safety verdict of both; ``other`` keeps any further check as it was written."""

    schedule: str | None = None
    spatial_conflicts: Mapping[str, Any] | None = None
    motion: MotionCheck | None = None
    safety: SafetyCheck | None = None
    other: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Checks:
        m, s = d.get("motion"), d.get("safety")
        motion = None if m is None else MotionCheck.from_json(m)
        other = {k: v for k, v in d.items() if k not in _CHECK_KEYS}
        safety = None if s is None else SafetyCheck.from_json(s)
        return cls(d.get("schedule"), d.get("spatial_conflicts"), motion, safety, other)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.schedule is not None:
            out["schedule"] = self.schedule
        if self.spatial_conflicts is not None:
            out["spatial_conflicts"] = self.spatial_conflicts
        if self.motion is not None:
            out["motion"] = self.motion.to_json()
        if self.safety is not None:
            out["safety"] = self.safety.to_json()
        return out | dict(self.other)


#: the top-level keys :class:`Plan` names; any other is kept in ``Plan.extra``
_PLAN_KEYS = (
    "schema",
    "name",
    "approach",
    "plybook",
    "cell",
    "makespan_s",
    "robots",
    "plies",
    "precedence",
    "assignment",
    "actions",
    "planner",
    "baseline",
    "checks",
    "requested_approach",
)


@dataclass(frozen=True, eq=False)
class Plan:
    """A plan document. ``plybook`` and ``cell`` are as written (relative to the plan file: :meth:`resolve`);
    ``extra`` holds top-level keys the types do not name, as they came."""

    schema: str
    approach: str
    makespan_s: float
    robots: tuple[str, ...]
    plies: tuple[str, ...]
    precedence: tuple[tuple[str, str], ...]
    actions: tuple[PlanAction, ...]
    planner: Planner
    name: str | None = None
    plybook: str | None = None
    cell: str | None = None
    #: ply -> the index of the gripper option it is laid with (None: the document has no assignment)
    assignment: Mapping[str, int] | None = None
    baseline: Baseline | None = None
    checks: Checks | None = None
    #: the approach asked for, when the plan is another's (the verify loop's one-at-a-time fallback, a
    #: planner that fell back to the traditional plan); None: the plan is the approach asked for
    requested_approach: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Plan:
        """The typed plan of a schema-valid document (:func:`validate` first: this reads, it does not check)."""
        b, c = d.get("baseline"), d.get("checks")
        return cls(
            schema=d["schema"],
            approach=d["approach"],
            makespan_s=d["makespan_s"],
            robots=tuple(d["robots"]),
            plies=tuple(d["plies"]),
            precedence=tuple((p[0], p[1]) for p in d["precedence"]),
            actions=tuple(PlanAction.from_json(a) for a in d["actions"]),
            planner=Planner.from_json(d["planner"]),
            name=d.get("name"),
            plybook=d.get("plybook"),
            cell=d.get("cell"),
            assignment=None if d.get("assignment") is None else dict(d["assignment"]),
            baseline=None if b is None else Baseline(b["approach"], b["makespan_s"], b["ratio"]),
            checks=None if c is None else Checks.from_json(c),
            requested_approach=d.get("requested_approach"),
            extra={k: v for k, v in d.items() if k not in _PLAN_KEYS},
        )

    def to_json(self) -> dict[str, Any]:
        """The JSON document (:func:`write_plan` validates and writes it)."""
        out: dict[str, Any] = {
            "schema": self.schema,
            "name": self.name,
            "approach": self.approach,
            "plybook": self.plybook,
            "cell": self.cell,
            "makespan_s": self.makespan_s,
            "robots": list(self.robots),
            "plies": list(self.plies),
            "precedence": [list(p) for p in self.precedence],
        }
        if self.assignment is not None:
            out["assignment"] = dict(self.assignment)
        out["actions"] = [a.to_json() for a in self.actions]
        out["planner"] = self.planner.to_json()
        if self.baseline is not None:
            b = self.baseline
            out["baseline"] = {"approach": b.approach, "makespan_s": b.makespan_s, "ratio": b.ratio}
        if self.checks is not None:
            out["checks"] = self.checks.to_json()
        if self.requested_approach is not None:
            out["requested_approach"] = self.requested_approach
        return out | dict(self.extra)

    def resolve(self, plan_path: str | os.PathLike[str], key: str) -> Path | None:
        """Absolute path of the ``plybook`` or ``cell`` (stored relative to the plan file), None: not named."""
        return _resolve({"plybook": self.plybook, "cell": self.cell}[key], plan_path)

    def of_kind(self, kind: ActionKind) -> tuple[PlanAction, ...]:
        return tuple(a for a in self.actions if a.kind is kind)

    def action(self, kind: ActionKind, ply: str | None) -> PlanAction | None:
        """The first ``kind`` action of ``ply`` (a ply is picked and placed once), None: there is none."""
        return next((a for a in self.actions if a.kind is kind and a.ply == ply), None)

    def lane(self, robot: str) -> list[PlanAction]:
        """``robot``'s actions in time order."""
        return sorted((a for a in self.actions if robot in a.robots), key=lambda a: (a.start_s, a.end_s))

    def trips(self) -> list[tuple[PlanAction, PlanAction, PlanAction]]:
        """Each two-ply trip as (the first ply's pick, the second ply's pick, the place that starts at the
        first ply's drop), in the order of the places; a trip whose picks are not in the plan is left out."""
        picks = {a.ply: a for a in self.of_kind(ActionKind.PICK)}
        return [
            (picks[a.from_ply], picks[a.ply], a)
            for a in self.of_kind(ActionKind.PLACE)
            if a.from_ply is not None and a.from_ply in picks and a.ply in picks
        ]

    def schedule(self) -> Schedule:
        """The :class:`Schedule` this plan describes (for the independent check)."""
        return Schedule(
            str(self.approach),
            tuple(a.schedule_action() for a in self.actions),
            planner=self.planner.to_json(),
        )

    def first_plies(self, n: int) -> Plan:
        """The plan of its first ``n`` plies by pick time (their actions only; quick runs). A place "from
        the drop" of a ply left out starts at the table instead (two plies per trip)."""
        order = [a.ply for a in sorted(self.of_kind(ActionKind.PICK), key=lambda a: a.start_s)]
        if n >= len(order):
            return self
        keep = set(order[:n])
        actions = tuple(
            a if a.from_ply is None or a.from_ply in keep else replace(a, from_ply=None)
            for a in self.actions
            if a.ply in keep
        )
        return replace(
            self,
            plies=tuple(p for p in self.plies if p in keep),
            actions=actions,
            makespan_s=max((a.end_s for a in actions), default=0.0),
        )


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


def _action(
    instance: Instance, a: Action, table_axis: dict[str, float | None], placed: dict[str, int] | None = None
) -> PlanAction:
    placed = placed or {}
    common = (a.kind, a.ply, a.robots, a.grippers, round(a.start_s, 6), round(a.end_s, 6), a.option)
    if a.ply is None or a.option is None:
        return PlanAction(*common, a.from_ply)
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
        axis[r] = AxisMove(round(frm, 3), round(to, 3))
    grips = tuple(Grip.from_json(p) for p in opt.grips) if a.kind is ActionKind.PICK else ()
    drops = tuple(Drop.from_json(p) for p in opt.drops) if a.kind is ActionKind.PLACE else ()
    return PlanAction(*common, a.from_ply, axis, grips, drops)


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
    """The plan document (:func:`build_plan`'s, dumped); ``extra`` adds top-level keys (``checks``)."""
    plan = build_plan(
        instance,
        schedule,
        plan_path=plan_path,
        plybook_path=plybook_path,
        cell_path=cell_path,
        baseline_makespan_s=baseline_makespan_s,
    )
    extra = dict(extra or {})
    if "checks" in extra:
        plan = replace(plan, checks=Checks.from_json(extra.pop("checks")))
    return replace(plan, extra=extra).to_json()


def build_plan(
    instance: Instance,
    schedule: Schedule,
    *,
    plan_path: str | os.PathLike[str],
    plybook_path: str | os.PathLike[str] | None = None,
    cell_path: str | os.PathLike[str] | None = None,
    baseline_makespan_s: float | None = None,
) -> Plan:
    """The typed plan; raises :class:`PlanningError` if the schedule fails the independent check."""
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
    baseline = None
    if baseline_makespan_s:
        baseline = Baseline(
            "traditional", round(baseline_makespan_s, 6), round(makespan / baseline_makespan_s, 6)
        )
    return Plan(
        schema=SCHEMA_ID,
        name=instance.name,
        approach=schedule.approach,
        plybook=_rel(plybook_path, base),
        cell=_rel(cell_path, base),
        makespan_s=round(makespan, 6),
        robots=tuple(instance.robots),
        plies=tuple(instance.plies),
        precedence=tuple((p[0], p[1]) for p in instance.precedence),
        assignment=dict(sched.chosen_options()),
        actions=tuple(_action(instance, a, table_axis, placed) for a in sched.actions),
        planner=Planner.from_json(schedule.planner),
        baseline=baseline,
    )


def validate(doc: dict[str, Any], source: str = "plan") -> None:
    """Raise :class:`InputError` naming ``source`` if ``doc`` is not a valid plan (version 1 or 2)."""
    if not isinstance(doc, dict):
        raise InputError(f"{source}: not a JSON object")
    if doc.get("schema") not in READABLE:
        raise InputError(
            f"{source}: schema is {doc.get('schema')!r}, expected {' or '.join(repr(v) for v in READABLE)}"
        )
    problem = validation.schema_problem(doc, SCHEMA_FILE)
    if problem is not None:
        raise InputError(f"{source}: invalid plan {problem}")


def write_plan(path: str | os.PathLike[str], doc: Plan | dict[str, Any]) -> None:
    """Validate the plan (typed, or its JSON) and write it atomically."""
    if isinstance(doc, Plan):
        doc = doc.to_json()
    validate(doc, str(path))
    atomic.write_json(path, doc)


def load_plan(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The schema-valid JSON of a plan file (:func:`read_plan` types it)."""
    path = validation.check_path_text(path, "plan")
    if not path.exists():
        raise InputError(f"{path}: no such plan file")
    doc = validation.read_json(path, "plan")
    validate(doc, str(path))
    return doc


def read_plan(path: str | os.PathLike[str]) -> Plan:
    """The typed plan of a plan file: read, schema-checked (one line naming the file and the field), typed."""
    return Plan.from_json(load_plan(path))


def resolve(doc: Plan | dict[str, Any], plan_path: str | os.PathLike[str], key: str) -> Path | None:
    """Absolute path of the plan's ``plybook`` or ``cell`` entry (stored relative to the plan file)."""
    return _resolve(getattr(doc, key) if isinstance(doc, Plan) else doc.get(key), plan_path)


def _resolve(value: str | None, plan_path: str | os.PathLike[str]) -> Path | None:
    if value is None:
        return None
    p = Path(value)
    return p if p.is_absolute() else (Path(plan_path).resolve().parent / p).resolve()


def typed(doc: Plan | Mapping[str, Any]) -> Plan:
    """The typed plan of ``doc``: a :class:`Plan` as it is, a schema-valid JSON typed once (for callers
    that still hold the JSON: the library's keyword form, a motion check's input)."""
    return doc if isinstance(doc, Plan) else Plan.from_json(doc)


def schedule_of(doc: Plan | dict[str, Any]) -> Schedule:
    """The :class:`Schedule` a schema-valid plan (typed, or its JSON) describes (for the independent check)."""
    return typed(doc).schedule()


def intrinsic_problems(doc: Plan | dict[str, Any]) -> list[str]:
    """Rules a plan must keep on its own: times, one robot lane at a time, each ply picked and placed once."""
    plan = typed(doc)
    problems: list[str] = []
    robots, plies = set(plan.robots), set(plan.plies)
    picks: dict[str, PlanAction] = {}
    places: dict[str, PlanAction] = {}
    lanes: dict[str, list[PlanAction]] = {r: [] for r in robots}
    for k, a in enumerate(plan.actions):
        where = f"actions[{k}] ({a.kind} {a.ply})"
        if not (0 <= a.start_s <= a.end_s <= validation.MAX_TIME_S * 365):
            problems.append(f"{where}: times {a.start_s}..{a.end_s} s do not run forwards from 0")
        unknown = [r for r in a.robots if r not in robots]
        if unknown:
            problems.append(f"{where}: robot {unknown[0]} is not one of the plan's robots")
            continue
        if a.ply is None or a.ply not in plies:
            problems.append(f"{where}: ply {a.ply!r} is not one of the plan's plies")
            continue
        if a.kind in (ActionKind.PICK, ActionKind.PLACE):
            seen = picks if a.kind is ActionKind.PICK else places
            if a.ply in seen:
                problems.append(f"{where}: ply {a.ply} is {a.kind}ed twice")
            seen[a.ply] = a
        for r in a.robots:
            lanes[r].append(a)
    for ply, pl in places.items():
        if ply not in picks or pl.start_s < picks[ply].end_s - 1e-6:
            problems.append(f"ply {ply} is placed before it is picked")
    for robot, lane in lanes.items():
        lane.sort(key=lambda a: (a.start_s, a.end_s))
        for prev, nxt in zip(lane, lane[1:], strict=False):
            if nxt.start_s < prev.end_s - 1e-6:
                problems.append(
                    f"{robot}: {nxt.kind} {nxt.ply} at {nxt.start_s} s overlaps "
                    f"{prev.kind} {prev.ply} ending at {prev.end_s} s"
                )
                break
    for before, after in plan.precedence:
        if before in places and after in places and places[after].start_s < places[before].end_s - 1e-6:
            problems.append(f"precedence: {after} is placed before {before} is down")
    end = max((a.end_s for a in plan.actions), default=0.0)
    if abs(end - plan.makespan_s) > 1e-3:
        problems.append(f"makespan_s {plan.makespan_s} is not the end of the last action ({end:.6g} s)")
    return problems
