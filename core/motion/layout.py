"""What the scene is built from, in metres: plan + plybook + cell, read once and checked (no bpy).

The core speaks millimetres; Blender speaks metres. Everything is converted here so the scene modules
never mix units, and every inconsistency between the three files is reported before a scene is touched.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..analysis import arm_model
from ..base.errors import InputError
from ..geometry.measures import rotation_2d
from ..geometry.vectors import cross3
from ..model.kinds import ActionKind
from ..model.plan import Grip, Plan, Pose
from ..robot.model import ArmModel, Track

if TYPE_CHECKING:
    from ..inputs.cell import Cell, Robot, Table
    from ..inputs.plybook import Ply, Plybook

MM = 0.001


def eye4() -> np.ndarray:
    """A fresh ``np.eye(4)`` (a copy of one, cheaper than building it)."""
    return _EYE4.copy()


_EYE4 = np.eye(4)


@dataclass(frozen=True)
class GripperLayout:
    id: str  # "R1.G1"
    kind: str  # "snake" | "needle" | ...
    width_m: float
    length_m: float
    curvature: str = "single"  # the most curved surface its pad takes: flat | single | double


@dataclass(frozen=True, eq=False)
class RobotLayout:
    """A robot on its linear axis; ``facing`` is the unit XY direction its arm reaches at A1 = 0."""

    id: str
    axis_origin: np.ndarray  # (3,) m, carriage position 0
    axis_dir: np.ndarray  # (3,) unit
    axis_min_m: float
    axis_max_m: float
    table_axis_m: float
    base_height_m: float
    facing: np.ndarray  # (3,) unit, horizontal
    grippers: tuple[GripperLayout, ...]
    reach_m: float = 2.9
    span_max_m: float | None = None  # how far apart the adjustable bar can hold two grippers (None: fixed)
    model: ArmModel | None = None  # the real arm the cell names (core.robot); None: sized from reach_m
    track: Track | None = None  # its linear axis as the model's E1 (speed, acceleration) when it names one
    #: the cell's robot (core.inputs.cell.Robot) when it names a model: the timeline asks its model the
    #: same per-leg motion times the planner's durations were built from (core.analysis.arm_model.motion)
    cell_robot: Any = None

    @property
    def gripper_ids(self) -> frozenset[str]:
        """The ids of this robot's grippers: which of a plan action's grippers are its own."""
        return frozenset(g.id for g in self.grippers)

    @cached_property
    def _base_axes(self) -> np.ndarray:
        """(3, 3) the base's X (facing), Y (Z × X) and Z (up) as columns: the same for every carriage
        position, so computed once (Z × X written out: exactly what ``np.cross`` gives)."""
        x = self.facing / np.linalg.norm(self.facing)
        return np.array([[x[0], -x[1], 0.0], [x[1], x[0], 0.0], [x[2], 0.0, 1.0]])

    def base_matrix(self, carriage_m: float) -> np.ndarray:
        """World pose of the robot base (A1 at the origin, +X = facing) with the carriage at ``carriage_m``."""
        return self.base_matrices(np.array([carriage_m], float))[0]

    def base_matrices(self, carriage_m: np.ndarray) -> np.ndarray:
        """(K, 4, 4) :meth:`base_matrix` at every carriage position of ``carriage_m`` (K,), in one call."""
        c = np.asarray(carriage_m, float).reshape(-1)
        m = np.zeros((len(c), 4, 4))
        m[:, :3, :3] = self._base_axes
        m[:, 3, 3] = 1.0
        m[:, :3, 3] = self.axis_origin + self.axis_dir * c[:, None] + np.array([0.0, 0.0, self.base_height_m])
        return m


@dataclass(frozen=True, eq=False)
class PlyLayout:
    """A ply: its draped target mesh (world m), the same vertices flat on the table, and its material."""

    id: str
    target: np.ndarray  # (N,3) m, draped on the tool
    flat: np.ndarray  # (N,3) m, lying on the table (where the cloth starts)
    faces: np.ndarray  # (M,3) int
    material: str
    thickness_m: float
    air_permeable: bool = False
    uv: np.ndarray | None = None  # (N,2) m, the flat pattern (the cloth mesh's UV map)
    drape: Any = (
        None  # core.inputs.materials.Drape: areal weight, bending length, shear, tack (class defaults noted)
    )

    @property
    def area_m2(self) -> float:
        t = self.flat[self.faces]
        return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


@dataclass(frozen=True, eq=False)
class TableLayout:
    center: np.ndarray  # (3,) m, centre of the top surface
    size: tuple[float, float]  # m, along X and Y
    top_m: float


@dataclass(frozen=True, eq=False)
class Layout:
    name: str
    #: the typed plan (of the plies simulated: ``max_plies`` may leave the later ones out)
    document: Plan
    plan_path: Path
    tool_vertices: np.ndarray  # (N,3) m
    tool_faces: np.ndarray
    table: TableLayout
    robots: tuple[RobotLayout, ...]
    plies: tuple[PlyLayout, ...]  # in plan order of placing (only the plies of the plan)
    meta: dict[str, Any] = field(default_factory=dict)
    acceptance: Any = None  # core.inputs.cell.Acceptance: placement tolerance, sag limit, breakaway stretch
    timing: Any = None  # core.inputs.cell.Timing: the phase durations the plan's actions were built from

    def robot(self, rid: str) -> RobotLayout:
        for r in self.robots:
            if r.id == rid:
                return r
        raise InputError(f"{self.plan_path}: robot {rid} is not in the cell")

    def ply(self, pid: str) -> PlyLayout:
        for p in self.plies:
            if p.id == pid:
                return p
        raise KeyError(pid)


def table_pose(vertices_uv_mm: np.ndarray, transform: dict[str, Any]) -> np.ndarray:
    """Flat pattern on the table: world_xy = R(angle)·uv + offset, z = z_mm (analysis' table_transform)."""
    a = math.radians(float(transform["angle_deg"]))
    r = rotation_2d(a)
    xy = np.asarray(vertices_uv_mm, float) @ r.T + np.asarray(transform["offset_mm"], float)
    z = np.full((len(xy), 1), float(transform["z_mm"]))
    return np.hstack([xy, z]) * MM


def contact_frame(pose: Pose | Mapping[str, Any]) -> np.ndarray:
    """4×4 world frame (m) of a gripper's contact face from a grip/drop (typed, or its JSON): X = length,
    Z = normal."""
    if isinstance(pose, Mapping):
        gripper, position, normal, direction = (
            pose.get("gripper"),
            pose["position_mm"],
            pose["normal"],
            pose["direction"],
        )
    else:
        gripper, position, normal, direction = pose.gripper, pose.position_mm, pose.normal, pose.direction
    n = np.asarray(normal, float)
    n /= np.linalg.norm(n)
    d = np.asarray(direction, float)
    d = d - n * float(d @ n)
    if np.linalg.norm(d) < 1e-9:
        raise InputError(f"gripper {gripper}: direction is parallel to the normal")
    d /= np.linalg.norm(d)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = d, cross3(n, d), n
    m[:3, 3] = np.asarray(position, float) * MM
    return m


def _table_transform(ply_id: str, grips: Sequence[Grip], where: str) -> dict[str, Any]:
    """The flat pattern's pose on the table, recovered from the plan's grips (uv ↔ table position).

    Two grips give the rigid transform from their two point pairs; one grip from its uv angle and world
    direction. The plan is the contract, so no analysis file is needed to lay the cloth where it is picked.
    """
    if not grips:
        raise InputError(f"{where}: the pick of ply {ply_id} carries no grips")
    uv = np.array([g.uv_mm for g in grips], float)
    xy = np.array([g.position_mm[:2] for g in grips], float)
    z = float(np.mean([g.position_mm[2] for g in grips]))
    if len(grips) >= 2 and np.linalg.norm(uv[-1] - uv[0]) > 1.0:
        du, dx = uv[-1] - uv[0], xy[-1] - xy[0]
        a = math.atan2(dx[1], dx[0]) - math.atan2(du[1], du[0])
    else:
        d = np.asarray(grips[0].direction, float)
        a = math.atan2(d[1], d[0]) - math.radians(float(grips[0].angle_deg))
    r = rotation_2d(a)
    t = np.mean(xy - uv @ r.T, axis=0)
    return {"angle_deg": math.degrees(a), "offset_mm": t.tolist(), "z_mm": z}


@dataclass(frozen=True, eq=False)
class _Sources:
    """The three files a layout is built from, read once: the plan, its plybook and its cell."""

    plan: Plan
    plan_path: Path
    book: Plybook
    book_path: Path
    cell: Cell
    cell_path: str | Path

    @property
    def where(self) -> str:
        return str(self.plan_path)


#: the plybooks and cells read in a :func:`reused_sources` block, by (kind, resolved path, mtime, size)
_REUSED: ContextVar[dict[tuple[str, str, int, int], Any] | None] = ContextVar("plyteam_sources", default=None)


@contextmanager
def reused_sources() -> Iterator[None]:
    """Within the block each plybook and cell file is read and validated once (its meshes with it) and
    reused while its path, mtime and size stay the same: the verify loop checks up to seven plans of
    one plybook and cell, and reading them again cost a second or more per plan. Forgotten on leaving."""
    token = _REUSED.set({})
    try:
        yield
    finally:
        _REUSED.reset(token)


def _reused(kind: str, path: str | Path, load: Callable[[Any], Any]) -> Any:
    """``load(path)``, or what it gave in this :func:`reused_sources` block for the same file."""
    cache = _REUSED.get()
    if cache is None:
        return load(path)
    try:
        resolved = Path(path).resolve()
        st = resolved.stat()
    except (OSError, ValueError):
        return load(path)  # its own clear line
    key = (kind, str(resolved), st.st_mtime_ns, st.st_size)
    if key not in cache:
        cache[key] = load(path)
    return cache[key]


def read_plybook(path: str | Path) -> Plybook:
    """:func:`core.inputs.plybook.load_plybook`, reused within :func:`reused_sources`."""
    from ..inputs.plybook import load_plybook

    return _reused("plybook", path, load_plybook)


def read_cell(path: str | Path) -> Cell:
    """:func:`core.inputs.cell.load_cell`, reused within :func:`reused_sources`."""
    from ..inputs.cell import load_cell

    return _reused("cell", path, load_cell)


def _read_sources(plan_path: Path, plan: Plan | None, cell_path: str | Path | None) -> _Sources:
    """Read the plan (unless given), the plybook it names and the cell (given, the plan's or the
    plybook's default), each a clear line when it is not named."""
    from ..model.plan import read_plan

    plan = read_plan(plan_path) if plan is None else plan
    where = str(plan_path)
    book_path = plan.resolve(plan_path, "plybook")
    if book_path is None:
        raise InputError(f"{where}: the plan names no plybook")
    book = read_plybook(book_path)
    cell_path = cell_path or plan.resolve(plan_path, "cell") or book.default_cell
    if cell_path is None:
        raise InputError(f"{where}: the plan names no cell file and the plybook has no default cell")
    return _Sources(plan, plan_path, book, book_path, read_cell(cell_path), cell_path)


def _check_book(src: _Sources) -> None:
    """Every ply of the plan is in the plybook, and the plybook's tool has a mesh."""
    known = {p.id for p in src.book.plies}
    missing = [p for p in src.plan.plies if p not in known]
    if missing:
        raise InputError(f"{src.where}: plies {', '.join(missing)} are not in the plybook {src.book_path}")
    if len(src.book.tool.vertices) == 0 or len(src.book.tool.faces) == 0:
        raise InputError(f"{src.book_path}: the tool has no mesh")


def robot_layout(r: Robot) -> RobotLayout:
    """A cell robot in metres; its model, track and itself kept when it names a
    model (the timeline asks the model the motion times)."""
    grippers = tuple(
        GripperLayout(g.id, g.type.kind, g.type.width_mm * MM, g.type.length_mm * MM, g.type.curvature)
        for g in r.grippers
    )
    return RobotLayout(
        id=r.id,
        axis_origin=np.asarray(r.axis.origin_mm, float) * MM,
        axis_dir=np.asarray(r.axis.direction, float),
        axis_min_m=r.axis.min_mm * MM,
        axis_max_m=r.axis.max_mm * MM,
        table_axis_m=r.table_axis_mm * MM,
        base_height_m=r.base_height_mm * MM,
        facing=arm_model.facing(r),
        grippers=grippers,
        reach_m=r.reach_mm * MM,
        span_max_m=r.span_max_mm * MM if r.span_max_mm else None,
        model=r.model,
        track=r.track if r.model is not None else None,
        cell_robot=r if r.model is not None else None,
    )


def _robot_layouts(src: _Sources, plan: Plan) -> tuple[RobotLayout, ...]:
    """The plan's robots, in its order, each looked up in the cell."""
    robots = []
    for rid in plan.robots:
        try:
            r = src.cell.robot(rid)
        except KeyError:
            raise InputError(f"{src.where}: robot {rid} is not in the cell {src.cell_path}") from None
        robots.append(robot_layout(r))
    return tuple(robots)


def _ply_layout(
    src: _Sources, ply: Ply, grips: Sequence[Grip], ply_resolution_mm: float | None, cloth: bool
) -> PlyLayout:
    """One plybook ply in metres: draped on the tool, flat on the table where its pick's grips say."""
    from ..inputs.materials import drape_of

    pid = ply.id
    tt = _table_transform(pid, grips, src.where)
    if ply.uv is None or len(ply.uv) != len(ply.vertices):
        raise InputError(f"{src.book_path}: ply {pid} has no flat pattern (uv) for every vertex")
    uv, verts, faces = ply.uv, ply.vertices, ply.faces
    if ply_resolution_mm is not None:
        uv, verts, faces = resample_ply(uv, verts, faces, ply.outline, ply_resolution_mm)
    return PlyLayout(
        id=pid,
        target=np.asarray(verts, float) * MM,
        flat=table_pose(uv, tt),
        faces=np.asarray(faces, int),
        uv=np.asarray(uv, float) * MM,
        material=ply.material.name,
        thickness_m=ply.thickness_mm * MM,
        air_permeable=bool(ply.material.air_permeable),
        drape=drape_of(ply.material, f"{src.book_path}: ply {pid}") if cloth else None,
    )


def _ply_layouts(
    src: _Sources, plan: Plan, ply_resolution_mm: float | None, cloth: bool
) -> tuple[PlyLayout, ...]:
    """The plan's plies in the order they are picked."""
    picks = sorted(plan.of_kind(ActionKind.PICK), key=lambda a: a.start_s)
    plies = []
    for pid in [a.ply for a in picks]:
        pick = next(a for a in picks if a.ply == pid)
        plies.append(_ply_layout(src, src.book.ply(pid), pick.grips, ply_resolution_mm, cloth))
    return tuple(plies)


def table_layout(t: Table) -> TableLayout:
    """The cell's table in metres, centred on its top surface."""
    return TableLayout(
        center=np.array([t.center_mm[0], t.center_mm[1], t.top_mm]) * MM,
        size=(t.size_mm[0] * MM, t.size_mm[1] * MM),
        top_m=t.top_mm * MM,
    )


def load_layout(
    plan_path: str | Path,
    max_plies: int | None = None,
    ply_resolution_mm: float | None = None,
    *,
    cloth: bool = True,
    cell_path: str | Path | None = None,
    plan: Plan | None = None,
) -> Layout:
    """Read and cross-check the plan, its plybook and its cell; convert to metres.

    ``max_plies`` keeps only the plan's first plies by pick time (quick runs); their actions only.
    ``ply_resolution_mm`` re-meshes every ply's flat pattern at that edge length (None = as given).
    ``cloth=False`` (the robots-only motion check) leaves each ply's ``drape`` None: the rigs need no
    material class, so a plybook without one can still be planned with ``--verify``.
    ``cell_path``: this cell instead of the plan's (the export for another cell with the same robots).
    ``plan``: the plan at ``plan_path`` already read (the export reads it first; validating a 120-ply
    plan against its schema twice cost a second).
    """
    plan_path = Path(plan_path)
    src = _read_sources(plan_path, plan, cell_path)
    _check_book(src)
    plan = src.plan if max_plies is None else src.plan.first_plies(max_plies)
    robots = _robot_layouts(src, plan)
    plies = _ply_layouts(src, plan, ply_resolution_mm, cloth)
    return Layout(
        name=plan.name or src.book.name,
        document=plan,
        plan_path=plan_path,
        tool_vertices=np.asarray(src.book.tool.vertices, float) * MM,
        tool_faces=np.asarray(src.book.tool.faces, int),
        table=table_layout(src.cell.table),
        robots=robots,
        plies=plies,
        meta={"plybook": str(src.book_path), "cell": str(src.cell_path)},
        acceptance=src.cell.acceptance,
        timing=src.cell.timing,
    )


def barycentric_map(uv: np.ndarray, values: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``values`` (per vertex of the uv mesh) interpolated at ``points`` (uv); nearest vertex outside it."""
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    v0, v1 = b - a, c - a
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    det = np.where(np.abs(det) < 1e-12, 1e-12, det)
    out = np.empty((len(points), values.shape[1]))
    for s in range(0, len(points), 256):
        p = points[s : s + 256]
        d = p[:, None, :] - a[None, :, :]
        l1 = (d[..., 0] * v1[:, 1] - d[..., 1] * v1[:, 0]) / det
        l2 = (v0[:, 0] * d[..., 1] - v0[:, 1] * d[..., 0]) / det
        l0 = 1 - l1 - l2
        worst = np.minimum(np.minimum(l0, l1), l2)  # > -eps inside; pick the best triangle per point
        t = np.argmax(worst, axis=1)
        rows = np.arange(len(p))
        w = np.stack([l0[rows, t], l1[rows, t], l2[rows, t]], axis=1)
        vals = np.einsum("ij,ijk->ik", w, values[faces[t]])
        outside = worst[rows, t] < -1e-3
        if outside.any():
            near = np.argmin(np.linalg.norm(p[outside][:, None] - uv[None], axis=2), axis=1)
            vals[outside] = values[near]
        out[s : s + 256] = vals
    return out


def resample_ply(uv: np.ndarray, vertices: np.ndarray, faces: np.ndarray, outline, resolution_mm: float):
    """Re-mesh a ply's flat pattern at ``resolution_mm`` edge length and carry the drape over (mm).

    Coarser meshes simulate faster (quick looks at long plans), finer ones drape more smoothly.
    """
    from ..geometry.meshing import triangulate_polygon

    if not resolution_mm > 0:
        raise InputError(f"ply resolution {resolution_mm} mm: must be positive")
    target = max(16, int(outline.area / resolution_mm**2))
    new_uv, new_faces = triangulate_polygon(outline, target)
    return (
        new_uv,
        barycentric_map(np.asarray(uv, float), np.asarray(vertices, float), np.asarray(faces, int), new_uv),
        new_faces,
    )
