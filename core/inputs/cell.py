"""Robot-cell loading: robots on linear axes, their grippers, the gripper library, table, timing.

The format is documented in docs/cell.md. The cell shares the plybook's world frame (mm, tool axis
along +X, Z up, robot axes parallel to X, pick table at negative X).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..base import validation
from ..base.errors import InputError
from ..robot.catalogue import DEFAULT_TRACK_ACCEL_MM_S2, model_named
from ..robot.model import ArmModel, Track
from .io_map import RobotIo, check_peers, parse_io
from .plybook import read_json

FORMAT = "plyteam.cell/1"
CURVATURES = ("flat", "single", "double")
#: names the collision checks give the cell's fixed objects and a robot's contact with itself
#: (core/planning/verify.py STATIC, plyteam_addon/sim/checks.py SELF): no robot may be called so
RESERVED_ROBOT_IDS = ("table", "tool", "self")


@dataclass(frozen=True)
class GripperType:
    """A kind of end effector: footprint, what it can hold, how far it bends along its length."""

    name: str
    kind: str  # snake | needle | conformal | ...
    vacuum: bool  # vacuum grippers cannot hold air-permeable material
    curvature: str  # the most curved surface it can drape: flat | single | double
    width_mm: float
    length_mm: float
    min_bend_radius_mm: float
    single_max_mm: float  # plies whose rectangle's long side is at most this take ONE gripper
    min_coverage: float  # share of the footprint that must lie on the ply
    edge_margin_mm: float

    def handles(self, curvature: str) -> bool:
        return CURVATURES.index(curvature) <= CURVATURES.index(self.curvature)


@dataclass(frozen=True)
class Gripper:
    id: str  # "R1.G1"
    type: GripperType
    mount: str


@dataclass(frozen=True)
class LinearAxis:
    origin_mm: tuple[float, float, float]
    direction: tuple[float, float, float]  # unit
    min_mm: float
    max_mm: float
    speed_mm_s: float
    accel_mm_s2: float = DEFAULT_TRACK_ACCEL_MM_S2  # E1's; KUKA publishes none (docs/robots.md)

    def clamp(self, a: float) -> float:
        return float(min(self.max_mm, max(self.min_mm, a)))

    def position_of(self, world_x: float) -> float:
        """Carriage position that puts the robot base abreast of ``world_x`` (clamped to the range)."""
        d = np.asarray(self.direction)
        o = np.asarray(self.origin_mm)
        return self.clamp((world_x - o[0]) / d[0] if abs(d[0]) > 1e-9 else 0.0)

    def point(self, a: float) -> np.ndarray:
        return np.asarray(self.origin_mm) + a * np.asarray(self.direction)


@dataclass(frozen=True)
class Robot:
    id: str
    axis: LinearAxis
    table_axis_mm: float
    reach_mm: float
    base_height_mm: float
    arm_speed_mm_s: float
    grippers: tuple[Gripper, ...]
    span_min_mm: float
    span_max_mm: float
    base_radius_mm: float = 300.0  # the base (carriage + column) sweeps this far around its rail
    model: ArmModel | None = None  # the real arm (core.robot); None: a cell without "model" (as before)
    io: RobotIo | None = None  # the I/O map the robot programs use (core/inputs/io_map.py); None: none given

    @property
    def track(self) -> Track:
        """The linear axis as the robot model's E1 (range, speed, acceleration)."""
        a = self.axis
        return Track(a.min_mm, a.max_mm, a.speed_mm_s, a.accel_mm_s2)

    def shoulder(self, a: float) -> np.ndarray:
        return self.axis.point(a) + np.array([0.0, 0.0, self.base_height_mm])

    def reaches(self, a: float, points: np.ndarray) -> bool:
        return bool(np.all(np.linalg.norm(np.atleast_2d(points) - self.shoulder(a), axis=1) <= self.reach_mm))

    def grippers_of(self, type_name: str) -> tuple[Gripper, ...]:
        return tuple(g for g in self.grippers if g.type.name == type_name)


@dataclass(frozen=True)
class Table:
    center_mm: tuple[float, float]
    size_mm: tuple[float, float]  # along its own x (angle_deg from world X) and y
    top_mm: float
    angle_deg: float


@dataclass(frozen=True)
class Timing:
    approach_s: float
    vacuum_s: float
    lift_s: float
    drape_base_s: float
    drape_s_per_m2: float
    retract_s: float
    team_sync_s: float


@dataclass(frozen=True)
class Acceptance:
    """When the simulation calls a laid ply wrong (docs/cell.md, "checks"): the process engineer's limits."""

    placement_tolerance_mm: float = 10.0  # RMS distance of the settled ply from its draped target
    max_sag_mm: float = 150.0  # free cloth below its pads while carried
    breakaway_stretch: float = 0.03  # pads pulled apart beyond the flat distance: the vacuum tears away
    inside_tool_mm: float = 2.0  # settled cloth behind the tool's working side: it went through the mould


@dataclass(frozen=True)
class Cell:
    name: str
    path: Path | None
    robots: tuple[Robot, ...]
    gripper_types: dict[str, GripperType]
    table: Table
    timing: Timing
    safety_distance_mm: float
    axes_may_cross: bool
    team_span_min_mm: float
    acceptance: Acceptance = Acceptance()
    max_grippers_per_ply: int = 2  # 4: long plies also get options with two grippers of each robot

    def robot(self, rid: str) -> Robot:
        for r in self.robots:
            if r.id == rid:
                return r
        raise KeyError(rid)

    def robot_of_gripper(self, gid: str) -> Robot:
        """The robot carrying gripper ``gid`` (ids are unique across the cell; the id's text means nothing)."""
        for r in self.robots:
            if any(g.id == gid for g in r.grippers):
                return r
        raise KeyError(gid)


L = validation.MAX_LENGTH_MM
MAX_ROBOTS = 16
MAX_GRIPPERS = 16  # per robot
MAX_GRIPPER_TYPES = 64
MAX_STEP_S = 3600.0  # one timing step of the cell
#: the keys each object of a cell file may carry (docs/cell.md); any other is refused with the nearest named
CELL_KEYS = frozenset(
    {
        "format",
        "units",
        "name",
        "gripper_types",
        "robots",
        "table",
        "timing",
        "safety_distance_mm",
        "axes_may_cross",
        "team_span_min_mm",
        "max_grippers_per_ply",
        "checks",
    }
)
GRIPPER_TYPE_KEYS = frozenset(
    {
        "kind",
        "vacuum",
        "curvature",
        "width_mm",
        "length_mm",
        "min_bend_radius_mm",
        "single_max_mm",
        "min_coverage",
        "edge_margin_mm",
    }
)
ROBOT_KEYS = frozenset(
    {
        "id",
        "axis",
        "grippers",
        "table_axis_mm",
        "reach_mm",
        "base_height_mm",
        "arm_speed_mm_s",
        "span_min_mm",
        "span_max_mm",
        "base_radius_mm",
        "model",
        "io",
    }
)
AXIS_KEYS = frozenset({"origin_mm", "direction", "min_mm", "max_mm", "speed_mm_s", "accel_mm_s2"})
MODEL_KEYS = frozenset({"urdf", "joints", "accelerations_deg_s2", "flange", "name"})
GRIPPER_KEYS = frozenset({"id", "type", "mount"})
TABLE_KEYS = frozenset({"center_mm", "size_mm", "top_mm", "angle_deg"})
TIMING_KEYS = frozenset(Timing.__dataclass_fields__)
ACCEPTANCE_KEYS = frozenset(Acceptance.__dataclass_fields__)


def _num(
    d: dict[str, Any],
    key: str,
    where: str,
    default: Any = validation._MISSING,
    positive: bool = False,
    lo: float = -L,
    hi: float = L,
    unit: str = "mm",
) -> float:
    if positive:
        lo = max(lo, 0.0)
    return validation.number(d, key, where, default, lo=lo, hi=hi, lo_open=positive and lo == 0.0, unit=unit)


def _vec(
    d: dict[str, Any], key: str, n: int, where: str, default: Any = validation._MISSING
) -> tuple[float, ...]:
    return validation.vector(d, key, n, where, default)


def _obj(d: Any, key: str, where: str) -> dict[str, Any]:
    return validation.obj(d, key, where)


def load_cell(path: str | Path) -> Cell:
    """Load and validate a cell file; raises InputError naming the file and the problem."""
    path = Path(path)
    return parse_cell(read_json(path, "cell"), f"cell {path}", path)


def parse_cell(doc: dict[str, Any], where: str, path: Path | None = None) -> Cell:
    validation.known_keys(doc, CELL_KEYS, where)
    fmt = doc.get("format", FORMAT)
    if fmt != FORMAT:
        raise InputError(f"{where}: unsupported format {validation._show(fmt)} (expected {FORMAT!r})")
    if doc.get("units", "mm") != "mm":
        raise InputError(
            f"{where}: unknown units {validation._show(doc.get('units'))} (cell files are in mm)"
        )
    types = _gripper_types(doc, where)
    robots = _robots(doc, types, where, path)
    table, timing = _table(doc, where), _timing(doc, where)
    crossing = validation.boolean(doc, "axes_may_cross", where, True)
    return Cell(
        name=validation.text(doc, "name", where, path.stem if path else "cell", 200),
        path=path,
        robots=robots,
        gripper_types=types,
        table=table,
        timing=timing,
        safety_distance_mm=_num(doc, "safety_distance_mm", where, 0.0, lo=0.0, hi=10_000.0),
        axes_may_cross=crossing,
        team_span_min_mm=_num(doc, "team_span_min_mm", where, 0.0, lo=0.0),
        max_grippers_per_ply=validation.integer(doc, "max_grippers_per_ply", where, 2, lo=1, hi=4),
        acceptance=_acceptance(doc, where),
    )


def _gripper_types(doc: dict[str, Any], where: str) -> dict[str, GripperType]:
    types: dict[str, GripperType] = {}
    types_doc = _obj(doc, "gripper_types", where)
    if len(types_doc) > MAX_GRIPPER_TYPES:
        raise InputError(f"{where}: more than {MAX_GRIPPER_TYPES} gripper types")
    for name, td in types_doc.items():
        validation.ident(name, f"{where}: gripper_types", "a gripper type name")
        w = f"{where}: gripper type {name}"
        if not isinstance(td, dict):
            raise InputError(f"{w}: must be an object")
        validation.known_keys(td, GRIPPER_TYPE_KEYS, w)
        curv = validation.choice(td, "curvature", CURVATURES, w, "single")
        vac = validation.boolean(td, "vacuum", w, True)
        length = _num(td, "length_mm", w, lo=1.0, hi=10_000.0)  # sizes >= 1 mm: no zero footprint
        types[name] = GripperType(
            name=name,
            kind=validation.ident(td.get("kind", name), w, "'kind'"),
            vacuum=vac,
            curvature=curv,
            width_mm=_num(td, "width_mm", w, lo=1.0, hi=10_000.0),
            length_mm=length,
            min_bend_radius_mm=_num(td, "min_bend_radius_mm", w, default=0.0, lo=0.0),
            single_max_mm=_num(td, "single_max_mm", w, default=length * 1.2, lo=1.0),
            min_coverage=_num(td, "min_coverage", w, default=0.4, lo=0.0, hi=1.0, unit=""),
            edge_margin_mm=_num(td, "edge_margin_mm", w, default=20.0, lo=0.0, hi=10_000.0),
        )
    return types


def _robots(
    doc: dict[str, Any], types: dict[str, GripperType], where: str, path: Path | None
) -> tuple[Robot, ...]:
    """Every robot, then what only the whole list can check: unique ids, the I/O peers, gripper ids."""
    robots_doc = validation.array(doc, "robots", where, min_len=1, max_len=MAX_ROBOTS)
    robots = [_robot(rd, k, types, where, path) for k, rd in enumerate(robots_doc)]
    ids = [r.id for r in robots]
    twice = sorted({i for i in ids if ids.count(i) > 1})
    if twice:
        raise InputError(f"{where}: robot id {twice[0]!r} is used twice (robot ids must be unique)")
    ios = {
        r.id: parse_io(rd["io"], f"{where}: robot {r.id}", tuple(g.id for g in r.grippers), tuple(ids), r.id)
        for r, rd in zip(robots, robots_doc, strict=True)
        if "io" in rd
    }
    check_peers(ios, where)
    robots = [replace(r, io=ios.get(r.id)) for r in robots]
    owners: dict[str, str] = {}
    for r in robots:  # a gripper is named by its id alone in plans, so ids are unique across the cell
        for g in r.grippers:
            if g.id in owners:
                raise InputError(
                    f"{where}: gripper id {g.id!r} is on robot {owners[g.id]} and on robot {r.id} "
                    "(gripper ids must be unique across the cell)"
                )
            owners[g.id] = r.id
    return tuple(robots)


def _robot(rd: Any, k: int, types: dict[str, GripperType], where: str, path: Path | None) -> Robot:
    if not isinstance(rd, dict):
        raise InputError(f"{where}: robots[{k}] must be an object with a string 'id'")
    validation.known_keys(rd, ROBOT_KEYS, f"{where}: robot {validation.label(rd, 'id', f'robots[{k}]')}")
    validation.ident(rd.get("id"), f"{where}: robots[{k}]", "'id'")
    if rd["id"].lower() in RESERVED_ROBOT_IDS:
        raise InputError(
            f"{where}: robots[{k}]: id {rd['id']!r} is reserved for the collision checks "
            f"({', '.join(RESERVED_ROBOT_IDS)}); name the robot otherwise"
        )
    w = f"{where}: robot {rd['id']}"
    axis = _axis(_obj(rd, "axis", w), f"{w} axis")
    grippers = _grippers(rd, types, w)
    table_axis = _num(rd, "table_axis_mm", w)
    if not axis.min_mm <= table_axis <= axis.max_mm:
        raise InputError(
            f"{w}: 'table_axis_mm' {table_axis:g} lies outside its axis range "
            f"{axis.min_mm:g}..{axis.max_mm:g} mm"
        )
    if _num(rd, "span_max_mm", w, 0.0) < _num(rd, "span_min_mm", w, 0.0):
        raise InputError(f"{w}: 'span_max_mm' is below 'span_min_mm'")
    return Robot(
        id=rd["id"],
        axis=axis,
        table_axis_mm=axis.clamp(table_axis),
        reach_mm=_num(rd, "reach_mm", w, lo=1.0),
        base_height_mm=_num(rd, "base_height_mm", w, 0.0),
        arm_speed_mm_s=_num(rd, "arm_speed_mm_s", w, lo=1.0, hi=L, unit="mm/s"),
        grippers=grippers,
        span_min_mm=_num(rd, "span_min_mm", w, 0.0, lo=0.0),
        span_max_mm=_num(rd, "span_max_mm", w, 0.0, lo=0.0),
        base_radius_mm=_num(rd, "base_radius_mm", w, 300.0, positive=True, hi=10_000.0),
        model=_robot_model(rd["model"], w, path) if "model" in rd else None,
    )


def _axis(ad: dict[str, Any], w: str) -> LinearAxis:
    validation.known_keys(ad, AXIS_KEYS, w)
    direction = np.asarray(_vec(ad, "direction", 3, w, [1.0, 0.0, 0.0]))
    if np.linalg.norm(direction) < 1e-9:
        raise InputError(f"{w}: 'direction' must not be zero")
    direction = direction / np.linalg.norm(direction)
    axis = LinearAxis(
        _vec(ad, "origin_mm", 3, w),
        tuple(float(x) for x in direction),
        _num(ad, "min_mm", w, 0.0),
        _num(ad, "max_mm", w),
        _num(ad, "speed_mm_s", w, lo=1.0, hi=L, unit="mm/s"),
        _num(ad, "accel_mm_s2", w, DEFAULT_TRACK_ACCEL_MM_S2, lo=1.0, hi=L, unit="mm/s2"),
    )
    if axis.max_mm < axis.min_mm:
        raise InputError(f"{w}: 'max_mm' is below 'min_mm'")
    return axis


def _grippers(rd: dict[str, Any], types: dict[str, GripperType], w: str) -> tuple[Gripper, ...]:
    grippers = []
    for gd in validation.array(rd, "grippers", w, [], max_len=MAX_GRIPPERS):
        if not isinstance(gd, dict):
            raise InputError(f"{w}: each gripper must be an object with a string 'id'")
        validation.known_keys(gd, GRIPPER_KEYS, f"{w}: gripper {validation.label(gd, 'id', '(no id)')}")
        gid = validation.ident(gd.get("id"), f"{w}: gripper", "'id'")
        gtype = gd.get("type")
        if not isinstance(gtype, str) or gtype not in types:
            raise InputError(f"{w}: gripper {gid} has unknown type {validation._show(gtype)}")
        grippers.append(
            Gripper(gid, types[gtype], validation.text(gd, "mount", f"{w}: gripper {gid}", "", 200))
        )
    if not grippers:
        raise InputError(f"{w}: has no grippers")
    return tuple(grippers)


def _table(doc: dict[str, Any], where: str) -> Table:
    td = _obj(doc, "table", where)
    w = f"{where} table"
    validation.known_keys(td, TABLE_KEYS, w)
    size = _vec(td, "size_mm", 2, w)
    if min(size) <= 0:
        raise InputError(f"{w}: 'size_mm' must be two positive lengths, not {list(size)}")
    return Table(
        _vec(td, "center_mm", 2, w),
        size,
        _num(td, "top_mm", w),
        _num(td, "angle_deg", w, 0.0, lo=-360.0, hi=360.0, unit="deg"),
    )


def _timing(doc: dict[str, Any], where: str) -> Timing:
    tm = _obj(doc, "timing", where)
    w = f"{where} timing"
    validation.known_keys(tm, TIMING_KEYS, w)
    return Timing(
        *(
            _num(tm, k, w, d, lo=0.0, hi=MAX_STEP_S, unit="s" if k.endswith("_s") else "s/m2")
            for k, d in (
                ("approach_s", 2.0),
                ("vacuum_s", 1.5),
                ("lift_s", 1.5),
                ("drape_base_s", 6.0),
                ("drape_s_per_m2", 8.0),
                ("retract_s", 2.0),
                ("team_sync_s", 1.0),
            )
        )
    )


def _robot_model(md: Any, where: str, path: Path | None) -> ArmModel:
    """A robot's ``model``: a catalogue name, or ``{"urdf": FILE, "joints": [A1..A6 names]}`` with optional
    ``accelerations_deg_s2`` (six), ``flange`` (a link) and ``name``; the file relative to the cell's folder."""
    if isinstance(md, str):
        return model_named(md, where)
    if not isinstance(md, dict) or "urdf" not in md:
        raise InputError(
            f"{where}: 'model' must be a model name or an object with 'urdf' and 'joints', not {validation._show(md)}"
        )
    validation.known_keys(md, MODEL_KEYS, f"{where}: model")
    from ..robot.urdf import load_urdf  # reads yourdfpy, which only URDF cells need

    w = f"{where}: model"
    file = validation.confined(path.parent if path else Path.cwd(), md["urdf"], w, "urdf")
    joints = validation.array(md, "joints", w, min_len=6, max_len=6)
    accels = None
    if "accelerations_deg_s2" in md:
        accels = list(_vec(md, "accelerations_deg_s2", 6, w))
        if min(accels) <= 0:
            raise InputError(f"{w}: 'accelerations_deg_s2' must all be positive")
    flange = validation.text(md, "flange", w, "", 200) or None
    name = validation.text(md, "name", w, "", 200) or None
    return load_urdf(file, joints, where, accelerations_deg_s2=accels, flange=flange, name=name).model


def _acceptance(doc: dict[str, Any], where: str) -> Acceptance:
    """The optional ``checks`` object: every limit positive (a zero tolerance would flag every ply)."""
    cd = _obj(doc, "checks", where) if "checks" in doc else {}
    validation.known_keys(cd, ACCEPTANCE_KEYS, f"{where} checks")
    d = Acceptance()
    # lengths at least 1 mm like every physical size; the stretch is a share (0 < s <= 1)
    ranges = {"breakaway_stretch": {"lo": 0.0, "hi": 1.0, "lo_open": True, "unit": ""}}
    return Acceptance(
        *(
            validation.number(
                cd, k, f"{where} checks", getattr(d, k), **ranges.get(k, {"lo": 1.0, "hi": L, "unit": "mm"})
            )
            for k in Acceptance.__dataclass_fields__
        )
    )
