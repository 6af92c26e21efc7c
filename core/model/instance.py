"""The scheduling instance: what every planner (traditional, ENHSP models, CP-SAT) needs, nothing more.

An :class:`Instance` is derived from an analysis (plies, gripper options, dependency matrix) and a cell
(speeds, dwell times) by :func:`core.analysis.durations.build_instance`, or written by hand in tests.
Durations are per ply and gripper option because every pick happens at the table and every place ends on the
tool: a robot's cycle for one ply is pick (at the table) → place (transport + drop) → return.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from ..analysis.partial_order import ancestors, topological_order
from .kinds import OptionKind

TABLE = "table"


@dataclass(frozen=True)
class Option:
    """One way of handling a ply: which robots and grippers, and how long each phase takes.

    ``return_s`` and ``axis_mm`` are per robot, in the order of ``robots``. ``grips``/``drops`` are
    JSON-ready pose dicts (see docs/plan.md) carried through to the plan for the Blender layer.
    """

    index: int
    robots: tuple[str, ...]
    grippers: tuple[str, ...]
    kind: OptionKind
    pick_s: float
    place_s: float
    return_s: tuple[float, ...]
    axis_mm: tuple[float, ...] = ()
    gripper_type: str = "snake"
    grips: tuple[dict[str, Any], ...] = ()
    drops: tuple[dict[str, Any], ...] = ()
    #: the transport share of ``place_s`` (table -> drop); the rest is the drape at the drop (None: unknown)
    transport_s: float | None = None
    #: how far the held ply reaches out from the gripper points, horizontally (for the workspace model)
    payload_mm: float = 0.0
    #: the robot of each gripper, in the order of ``grippers`` (from the cell: a gripper's id says nothing
    #: about its robot). Left empty by hand-built instances: a one-robot option owns all its grippers, a
    #: team lists as many per robot, robot by robot in the order of ``robots`` (core.analysis.grippers).
    gripper_robots: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", OptionKind(self.kind))  # the JSON string or the member
        if not self.robots or len(set(self.robots)) != len(self.robots):
            raise ValueError(f"option {self.index}: robots must be distinct and non-empty")
        if len(self.return_s) != len(self.robots):
            raise ValueError(f"option {self.index}: one return duration per robot")
        if self.axis_mm and len(self.axis_mm) != len(self.robots):
            raise ValueError(f"option {self.index}: one axis position per robot")
        if min(self.pick_s, self.place_s, *self.return_s) < 0:
            raise ValueError(f"option {self.index}: negative duration")
        if not self.gripper_robots and len(self.robots) == 1:
            object.__setattr__(self, "gripper_robots", self.robots * len(self.grippers))
        elif not self.gripper_robots and len(self.grippers) % len(self.robots) == 0:
            each = len(self.grippers) // len(self.robots)
            object.__setattr__(self, "gripper_robots", tuple(r for r in self.robots for _ in range(each)))
        if len(self.gripper_robots) != len(self.grippers) or not set(self.gripper_robots) <= set(self.robots):
            raise ValueError(f"option {self.index}: one robot of the option per gripper ('gripper_robots')")

    def grippers_of(self, robot: str) -> tuple[str, ...]:
        """The option's grippers on ``robot``, in option order."""
        return tuple(g for g, r in zip(self.grippers, self.gripper_robots, strict=True) if r == robot)

    def poses_of(self, robot: str, poses: tuple[dict[str, Any], ...]) -> list[dict[str, Any]]:
        """The grip or drop poses (``grips``/``drops``) of ``robot``'s grippers."""
        mine = set(self.grippers_of(robot))
        return [p for p in poses if p.get("gripper") in mine]

    @property
    def is_team(self) -> bool:
        return len(self.robots) > 1

    def return_of(self, robot: str) -> float:
        return self.return_s[self.robots.index(robot)]

    def axis_of(self, robot: str) -> float | None:
        return self.axis_mm[self.robots.index(robot)] if self.axis_mm else None

    def cycle_s(self, robot: str) -> float:
        """Time the robot is busy with this ply when nothing makes it wait."""
        return self.pick_s + self.place_s + self.return_of(robot)


def undominated(opts: tuple[Option, ...] | list[Option], *, same_axis: bool = False) -> list[Option]:
    """Options no other option of the ply beats: same robots, no phase longer (e.g. the twin gripper
    of the same robot); of exact twins the first. Dropping the others removes symmetric choices
    without losing any optimum, in every model where a phase never gets longer by being shorter.
    ``same_axis``: an option beats another only at the same axis positions (when axes may not cross).
    """

    def beats(a: Option, b: Option) -> bool:
        return (
            a.robots == b.robots
            and a.pick_s <= b.pick_s
            and a.place_s <= b.place_s
            and all(x <= y for x, y in zip(a.return_s, b.return_s, strict=True))
            and (not same_axis or a.axis_mm == b.axis_mm)
        )

    return [
        o
        for k, o in enumerate(opts)
        if not any(beats(p, o) and (not beats(o, p) or j < k) for j, p in enumerate(opts) if j != k)
    ]


@dataclass(frozen=True)
class Rail:
    """A robot's linear axis in world mm and the height of its arm's shoulder above the carriage."""

    origin_mm: tuple[float, float, float]
    direction: tuple[float, float, float]
    base_height_mm: float
    #: the cell's carriage and arm speeds and retract dwell (core/analysis/durations.py); None: unknown, the
    #: two-per-trip move between drops is then estimated from the options (core.analysis.trips)
    axis_speed_mm_s: float | None = None
    arm_speed_mm_s: float | None = None
    retract_s: float | None = None
    #: how far apart the robot can hold two of its grippers (the cell's span_max_mm; None: unknown)
    gripper_span_mm: float | None = None

    def shoulder(self, a: float) -> tuple[float, float, float]:
        o, d = self.origin_mm, self.direction
        return (o[0] + a * d[0], o[1] + a * d[1], o[2] + a * d[2] + self.base_height_mm)


@dataclass(frozen=True)
class Region:
    """Axis-aligned box (world mm) of a ply's draped shape: where robots work when dropping it."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def distance(self, other: Region) -> float:
        gaps = [
            max(0.0, max(a_lo, b_lo) - min(a_hi, b_hi))
            for a_lo, a_hi, b_lo, b_hi in zip(self.lo, self.hi, other.lo, other.hi, strict=True)
        ]
        return sum(g * g for g in gaps) ** 0.5


@dataclass(frozen=True)
class PhaseConflict:
    """Phase ``phase_a`` of ply ``a`` and phase ``phase_b`` of ply ``b`` may not overlap in time when
    different robots do them, whichever robots and gripper options the plan chooses (so a re-plan cannot
    dodge it by swapping robots). Phases are core.checks.workspace's: hold (pick and wait at the table),
    transport, drape, return. Added by ``plyteam plan --verify`` where the motion check saw a collision.
    """

    a: str
    phase_a: str
    b: str
    phase_b: str

    def __post_init__(self) -> None:
        if self.a == self.b:
            raise ValueError(f"a phase conflict needs two plies, not {self.a} twice")

    def key(self) -> tuple[tuple[str, str], tuple[str, str]]:
        """Orientation-free identity: the two (ply, phase) ends, sorted."""
        ends = sorted([(self.a, str(self.phase_a)), (self.b, str(self.phase_b))])
        return ends[0], ends[1]


@dataclass(frozen=True)
class Instance:
    """Plies in plybook order, their options, the precedence pairs, and cell facts planners use."""

    name: str
    robots: tuple[str, ...]
    plies: tuple[str, ...]
    options: tuple[tuple[Option, ...], ...]  # options[i] belongs to plies[i]
    precedence: tuple[tuple[str, str], ...]  # (before, after): the dependency matrix pairs
    table_axis_mm: tuple[float, ...] = ()  # per robot, where it stands to pick
    regions: tuple[Region | None, ...] = ()  # per ply, or empty
    safety_distance_mm: float = 0.0
    axes_may_cross: bool = True
    rails: tuple[Rail, ...] = ()  # per robot, or empty (no workspace geometry)
    #: planners keep the arms' workspaces apart (core.checks.workspace); off: the region and axis rules only
    workspace_model: bool = False
    #: a robot may pick a second single-gripper ply with its free gripper before placing the first
    #: (core.analysis.trips says when the geometry allows it); the check accepts such trips only when on
    two_per_trip: bool = False
    #: extra phase pairs that may not overlap in time (``plyteam plan --verify``); every planner and the
    #: spatial check respect them
    phase_conflicts: tuple[PhaseConflict, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        if len(self.options) != len(self.plies):
            raise ValueError("one options tuple per ply")
        if len(set(self.plies)) != len(self.plies):
            raise ValueError("ply ids must be unique")
        known = set(self.plies)
        for before, after in self.precedence:
            if before not in known or after not in known:
                raise ValueError(f"precedence ({before}, {after}) names an unknown ply")
        for ply, opts in zip(self.plies, self.options, strict=True):
            if not opts:
                raise ValueError(f"ply {ply} has no gripper option")
            for opt in opts:
                missing = set(opt.robots) - set(self.robots)
                if missing:
                    raise ValueError(f"ply {ply} option {opt.index} uses unknown robot(s) {sorted(missing)}")
        for c in self.phase_conflicts:
            if c.a not in known or c.b not in known:
                raise ValueError(f"phase conflict {c.a}/{c.b} names an unknown ply")

    def index(self, ply: str) -> int:
        return self.plies.index(ply)

    def options_of(self, ply: str) -> tuple[Option, ...]:
        return self.options[self.plies.index(ply)]

    def option(self, ply: str, index: int) -> Option:
        for opt in self.options_of(ply):
            if opt.index == index:
                return opt
        raise KeyError(f"ply {ply} has no option {index}")

    def predecessors(self, ply: str) -> tuple[str, ...]:
        return self._preds.get(ply, ())

    @cached_property
    def _preds(self) -> dict[str, tuple[str, ...]]:
        out: dict[str, list[str]] = {}
        for b, a in self.precedence:
            out.setdefault(a, []).append(b)
        return {a: tuple(bs) for a, bs in out.items()}

    def layup_order(self) -> list[str]:
        """Plybook order, except that a ply never comes before one it depends on (stable topological sort)."""
        return topological_order(self.plies, self.predecessors, self.name)

    def ancestors(self) -> dict[str, frozenset[str]]:
        """Every ply a ply (transitively) depends on."""
        return ancestors(self.plies, self.predecessors)

    def region_of(self, ply: str) -> Region | None:
        return self.regions[self.plies.index(ply)] if self.regions else None

    def rail_of(self, robot: str) -> Rail | None:
        return self.rails[self.robots.index(robot)] if self.rails else None

    def table_axis_of(self, robot: str) -> float | None:
        return self.table_axis_mm[self.robots.index(robot)] if self.table_axis_mm else None
