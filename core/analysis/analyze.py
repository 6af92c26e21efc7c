"""From a plybook and a cell to ply properties, gripper options and the partial order of plies.

``analyze(plybook, cell)`` is the single entry point; ``Analysis.to_json()`` is analysis.json.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..base.errors import InputError
from ..drape.fit import TargetFit, ToolFit, target_fit
from ..drape.sag import predict_carried_sag
from ..geometry.measures import Curvature, Rect, SurfaceMap, curvature, enclosing_rect
from ..inputs.cell import Cell
from ..inputs.materials import DEFAULTS, FROM_PLYBOOK
from ..inputs.plybook import Material, Ply, Plybook, Tool
from . import cellfit
from .cellfit import Fix
from .dependencies import DependencyGraph, Surface, dependencies
from .feasibility import (
    Feasibility,
    PlyProblem,
    beyond_reach,
    cell_layout,
    clashes,
    reach_gaps,
    tool_clashes,
)
from .grippers import GripperOption, enumerate_options, fits_table, option_pads, table_transform
from .overhang import Overhang, overhang
from .table_turn import TableTurn, TurnSource, choose_turn

SCHEMA = "plyteam.analysis/1"


@dataclass(frozen=True, eq=False)
class PlyAnalysis:
    id: str
    sequence: int
    material: Material
    thickness_mm: float
    area_mm2: float  # flat pattern (= cut piece)
    draped_area_mm2: float
    perimeter_mm: float
    rect: Rect
    curvature: Curvature
    bbox_mm: tuple[tuple[float, float, float], tuple[float, float, float]]
    table_transform: dict[str, Any]
    gripper_options: tuple[GripperOption, ...]
    table_turn: TableTurn = TableTurn(0.0, TurnSource.LAYOUT)  # on the table end for end or not
    max_shear_deg: float | None = None  # plies draped by plyteam (core.drape.net): largest cell shear
    bending_length_mm: float | None = None  # for the sag prediction; None: the material names no class
    bending_length_source: str = "none"  # material | class default | none
    sag_dropped: tuple[GripperOption, ...] = ()  # predicted past max_sag_mm, the ply has better options
    every_option_sags: bool = False  # all options predicted past max_sag_mm: kept, flagged
    target_fit: TargetFit | None = None  # draped shape vs the tool's working side (core.drape.fit)
    overhang: Overhang | None = None  # part of the target with no tool under it (core.analysis.overhang)

    @property
    def shear_locked(self) -> bool:
        """The fabric must shear beyond its locking angle here: it will wrinkle."""
        return self.max_shear_deg is not None and self.max_shear_deg > self.material.locking_angle_deg

    @property
    def aspect_ratio(self) -> float:
        return self.rect.length_mm / self.rect.width_mm if self.rect.width_mm > 0 else float("inf")

    @property
    def grippers_needed(self) -> int:
        return min(len(o.grippers) for o in self.gripper_options)

    def to_json(self) -> dict[str, Any]:
        r = self.rect
        return {
            "id": self.id,
            "sequence": self.sequence,
            "material": {
                "name": self.material.name,
                "air_permeable": self.material.air_permeable,
                "areal_weight_gsm": self.material.areal_weight_gsm,
                "class": self.material.drape_class,
                "locking_angle_deg": self.material.locking_angle_deg,
            },
            "max_shear_deg": None if self.max_shear_deg is None else round(self.max_shear_deg, 3),
            "shear_locked": self.shear_locked,
            "thickness_mm": self.thickness_mm,
            "area_mm2": round(self.area_mm2, 2),
            "draped_area_mm2": round(self.draped_area_mm2, 2),
            "perimeter_mm": round(self.perimeter_mm, 2),
            "rect": {
                "length_mm": round(r.length_mm, 3),
                "width_mm": round(r.width_mm, 3),
                "angle_deg": round(r.angle_deg, 4),
                "center_uv_mm": [round(c, 3) for c in r.center_uv],
            },
            "aspect_ratio": round(self.aspect_ratio, 4),
            "curvature": self.curvature.kind,
            "min_bend_radius_mm": None
            if self.curvature.min_bend_radius_mm is None
            else round(self.curvature.min_bend_radius_mm, 2),
            "gaussian_curvature_per_mm2": float(f"{self.curvature.gaussian_median:.4e}"),
            "mean_curvature_per_mm": float(f"{self.curvature.mean_median:.4e}"),
            "weight_g": round(self.area_mm2 * 1e-6 * self.material.areal_weight_gsm, 2),
            "bbox_mm": {"lo": list(self.bbox_mm[0]), "hi": list(self.bbox_mm[1])},
            "table_transform": self.table_transform,
            "table_turn": self.table_turn.to_json(),
            "gripper_options": [o.to_json() for o in self.gripper_options],
            "sag": {
                "bending_length_mm": self.bending_length_mm,
                "bending_length_source": self.bending_length_source,
                "every_option_sags": self.every_option_sags,
                "dropped_options": [o.to_json() for o in self.sag_dropped],
            },
            "target_behind_tool": None if self.target_fit is None else self.target_fit.to_json(),
            "overhang": None if self.overhang is None else self.overhang.to_json(),
        }


@dataclass(frozen=True, eq=False)
class Analysis:
    name: str
    plybook_path: Path | None
    cell: Cell
    plies: tuple[PlyAnalysis, ...]
    graph: DependencyGraph
    feasibility: Feasibility = Feasibility()  # plies left out (keep_going) and cell/tool clashes

    @property
    def dependencies(self) -> tuple[tuple[str, str], ...]:
        return self.graph.pairs

    @property
    def hull(self) -> tuple[tuple[str, str], ...]:
        return self.graph.hull

    @property
    def immediate(self) -> tuple[tuple[str, str], ...]:
        return self.graph.immediate

    def ply(self, ply_id: str) -> PlyAnalysis:
        for p in self.plies:
            if p.id == ply_id:
                return p
        raise KeyError(ply_id)

    def to_json(self) -> dict[str, Any]:
        levels = self.graph.levels()
        return {
            "schema": SCHEMA,
            "name": self.name,
            "plybook": str(self.plybook_path) if self.plybook_path else None,
            "cell": str(self.cell.path) if self.cell.path else None,
            "robots": [r.id for r in self.cell.robots],
            "table_axis_mm": {r.id: r.table_axis_mm for r in self.cell.robots},
            "plies": [p.to_json() | {"level": levels[p.id]} for p in self.plies],
            "dependencies": [list(p) for p in self.graph.pairs],
            "overlaps": [
                {
                    "lower": o.lower,
                    "upper": o.upper,
                    "area_mm2": round(o.area_mm2, 1),
                    "offset_mm": round(o.offset_mm, 3),
                }
                for o in self.graph.overlaps
            ],
            "hull": [list(p) for p in self.graph.hull],
            "reduction": [list(p) for p in self.graph.reduction],
            "immediate": [list(p) for p in self.graph.immediate],
            "infeasible": [p.to_json() for p in self.feasibility.plies],
            "cell_clashes": list(self.feasibility.cell),
        }


@dataclass(frozen=True, eq=False)
class _Measures:
    """A ply's shape as the checks and the report read it: enclosing rectangle, curvature, one line."""

    rect: Rect
    curvature: Curvature
    summary: str  # "L x W mm, kind-curved, material" (the feasibility table's row)

    @classmethod
    def of(cls, ply: Ply) -> _Measures:
        rect = enclosing_rect(ply.outline)
        curv = curvature(ply.vertices, ply.faces, ply.boundary_vertices)
        summary = (
            f"{rect.length_mm:.0f} x {rect.width_mm:.0f} mm, {curv.kind}-curved, "
            f"{'air-permeable ' if ply.material.air_permeable else ''}{ply.material.name}"
        )
        return cls(rect, curv, summary)


@dataclass(frozen=True)
class _Blocking:
    """What keeps a ply out whatever its grippers: (kind, reason) lines and the cell fixes they call for."""

    reasons: tuple[tuple[str, str], ...]
    fixes: tuple[Fix, ...]

    @property
    def off_table(self) -> bool:
        """The flat pattern does not fit the table: nothing else is worth checking."""
        return any(k == "table" for k, _r in self.reasons)


def _table_block(rect: Rect, cell: Cell, tool_vertices: np.ndarray) -> _Blocking:
    """The flat pattern against the table, with the table size that would take it."""
    if fits_table(rect, cell.table):
        return _Blocking((), ())
    fix = cellfit.table_size_fix(rect.length_mm, rect.width_mm, cell.table, tool_vertices)
    reason = (
        f"flat pattern {rect.length_mm:.0f} x {rect.width_mm:.0f} mm does not fit the "
        f"table ({cell.table.size_mm[0]:.0f} x {cell.table.size_mm[1]:.0f} mm; {fix.text()})"
    )
    return _Blocking((("table", reason),), (fix,))


def _reach_block(ply: Ply, cell: Cell) -> _Blocking:
    """The draped ply against every robot's reach, with the robot change that would reach it."""
    far = beyond_reach(ply.vertices, cell)
    if far is None:
        return _Blocking((), ())
    fix = _anywhere_fix(cell, ply.vertices)
    reason = (
        f"a point {far[0]:.0f} mm beyond every robot's reach at "
        f"({far[1][0]:.0f}, {far[1][1]:.0f}, {far[1][2]:.0f}) mm" + (f"; {fix.text()}" if fix.changes else "")
    )
    return _Blocking((("reach", reason),), (fix,) if fix.changes else ())


def _blocking(ply: Ply, rect: Rect, cell: Cell, tool_vertices: np.ndarray) -> _Blocking:
    """Table, reach and cell clashes, in that order, all of them (one report lists every problem)."""
    table, reach = _table_block(rect, cell, tool_vertices), _reach_block(ply, cell)
    clash = tuple(("cell", c) for c in clashes(f"ply {ply.id}", ply.vertices, cell))
    return _Blocking(table.reasons + reach.reasons + clash, table.fixes + reach.fixes)


def _ply_analysis(
    ply: Ply,
    m: _Measures,
    smap: SurfaceMap,
    turn: TableTurn,
    tt: tuple[float, np.ndarray, float],
    options: list[GripperOption],
    cell: Cell,
    tool_fit: ToolFit,
) -> PlyAnalysis:
    """A ply with options: its sag-screened options, table pose, fit against the tool and overhang."""
    c_mm, c_src = bending_length_of(ply.material)
    options, dropped, all_sag = screen_sag(options, ply.outline, cell, c_mm)
    on_tool = tool_fit.surface.project(ply.vertices)  # once, for the target's depth and overhang
    lo = tuple(round(float(x), 3) for x in ply.vertices.min(axis=0))
    hi = tuple(round(float(x), 3) for x in ply.vertices.max(axis=0))
    angle, t, z = tt
    return PlyAnalysis(
        id=ply.id,
        sequence=ply.sequence,
        material=ply.material,
        thickness_mm=ply.thickness_mm,
        area_mm2=float(ply.outline.area),
        draped_area_mm2=float(smap.farea.sum()),
        perimeter_mm=float(ply.outline.length),
        rect=m.rect,
        curvature=m.curvature,
        bbox_mm=(lo, hi),
        table_transform={
            "angle_deg": round(float(angle), 6) + 0.0,
            "offset_mm": [round(float(x), 3) for x in t],
            "z_mm": float(z),
        },
        table_turn=turn,
        gripper_options=tuple(options),
        max_shear_deg=None if ply.shear_deg is None else float(np.nanmax(np.abs(ply.shear_deg))),
        bending_length_mm=c_mm,
        bending_length_source=c_src,
        sag_dropped=tuple(dropped),
        every_option_sags=all_sag,
        target_fit=target_fit(tool_fit, ply.vertices, cell.acceptance.inside_tool_mm, on_tool),
        overhang=overhang(tool_fit.surface, ply.vertices, smap, ply.outline, on_tool),
    )


def _analyze_ply(ply: Ply, cell: Cell, tool: Tool, tool_fit: ToolFit) -> PlyAnalysis | PlyProblem:
    """One ply: its analysis, or the problem that keeps it out (blocking reasons, or no gripper option)."""
    m = _Measures.of(ply)
    blocked = _blocking(ply, m.rect, cell, tool.vertices)
    if blocked.off_table:
        return PlyProblem(ply.id, m.summary, blocked.reasons, blocked.fixes)
    smap = SurfaceMap(ply.vertices, ply.faces, ply.uv, ply.outline)
    turn = choose_turn(m.rect, ply.uv, ply.vertices, cell, ply.table_turn_deg)
    tt = table_transform(m.rect, cell.table, turn.deg)
    options, why, fixes = enumerate_options(
        ply.id, ply.outline, m.rect, m.curvature.kind, ply.material.air_permeable, smap, cell, tt
    )
    if not options or blocked.reasons:
        reasons = blocked.reasons + tuple(why) or (("cell", "the cell has no grippers"),)
        return PlyProblem(ply.id, m.summary, reasons, blocked.fixes, tuple(fixes))
    return _ply_analysis(ply, m, smap, turn, tt, options, cell, tool_fit)


def _dependency_graph(plybook: Plybook, kept: set[str]) -> DependencyGraph:
    """The partial order of the plies analysed (those left out have no place in it)."""
    surfaces = [
        Surface(p.id, p.sequence, p.thickness_mm, p.vertices, p.faces, p.uv, p.outline, p.boundary, p.holes)
        for p in plybook.plies
        if p.id in kept
    ]
    return dependencies(surfaces, plybook.stacking)


def analyze(plybook: Plybook, cell: Cell, keep_going: bool = False) -> Analysis:
    """Analyse every ply, enumerate its gripper options and build the dependency matrix.

    Every ply and the cell/tool layout are checked before anything fails, so one report lists all
    problems (``Analysis.feasibility``). Without ``keep_going`` any problem raises one InputError;
    with it, plies without an option are left out and the rest is analysed.
    """
    cell_issues = cell_layout(cell) + tool_clashes(
        "the tool", plybook.tool.vertices, plybook.tool.faces, cell
    )
    tool_fit = ToolFit.of(plybook.tool.vertices, plybook.tool.faces, plybook.surface)
    each = [_analyze_ply(ply, cell, plybook.tool, tool_fit) for ply in plybook.plies]
    results = [a for a in each if isinstance(a, PlyAnalysis)]
    problems = [a for a in each if isinstance(a, PlyProblem)]
    feas = Feasibility(tuple(problems), tuple(cell_issues))
    if not feas.ok and (not keep_going or cell_issues or not results):
        raise FeasibilityError(feas, len(plybook.plies))
    graph = _dependency_graph(plybook, {r.id for r in results})
    return Analysis(plybook.name, plybook.path, cell, tuple(results), graph, feas)


def _anywhere_fix(cell: Cell, vertices: np.ndarray) -> Fix:
    """The smallest change of one robot that brings every point beyond all robots' reach within its."""
    far = vertices[reach_gaps(vertices, cell) > 0]
    fixes = [cellfit.anywhere_fix(cell, r, far) for r in cell.robots if r.model is None]  # no reach to raise
    return min((f for f in fixes if f.changes), key=lambda f: f.size_mm, default=Fix(()))


def bending_length_of(material: Material) -> tuple[float | None, str]:
    """The bending length (mm) the sag prediction uses: the material's own, else its class default.

    A material that names no class gets no prediction (planning does not require the class; guessing
    one would drop options on a number nobody gave).
    """
    if material.bending_length_mm is not None:
        return float(material.bending_length_mm), "material"
    if material.class_given and material.drape_class in FROM_PLYBOOK:
        return DEFAULTS[FROM_PLYBOOK[material.drape_class]].bending_length_mm, "class default"
    return None, "none"


def screen_sag(
    options: list[GripperOption], outline, cell: Cell, bending_length_mm: float | None
) -> tuple[list[GripperOption], list[GripperOption], bool]:
    """Predict each option's carried sag (core.drape.sag); drop those past the cell's ``max_sag_mm`` when
    the ply has an option within it, so no planner can choose a sagging grip over a good one.

    Returns (kept options, renumbered 0..n-1; dropped ones, with their first index; every option sags).
    Options sharing footprints (a pair and a team on the same rims) share one prediction.
    """
    if bending_length_mm is None:
        return options, [], False
    cache: dict[tuple, float] = {}
    rated = []
    for o in options:
        key = (o.gripper_type, tuple((tuple(g["uv_mm"]), g["angle_deg"]) for g in o.grips))
        key += (tuple(tuple(d["position_mm"]) for d in o.drops),)
        if key not in cache:
            pads = option_pads(o, cell.gripper_types[o.gripper_type])
            cache[key] = predict_carried_sag(outline, pads, bending_length_mm).sag_mm
        rated.append(replace(o, predicted_sag_mm=cache[key]))
    limit = cell.acceptance.max_sag_mm
    ok = [o for o in rated if o.predicted_sag_mm <= limit]
    if not ok:
        return rated, [], bool(rated)
    dropped = [o for o in rated if o.predicted_sag_mm > limit]
    return [replace(o, index=k) for k, o in enumerate(ok)], dropped, False


class FeasibilityError(InputError):
    """Plies without options or cell/tool clashes; ``report`` holds all of them for the table."""

    def __init__(self, report: Feasibility, total: int) -> None:
        super().__init__(report.one_line(total))
        self.report = report
