"""Action durations from the cell, and the scheduling :class:`~core.model.instance.Instance` of an analysis.

Formulas (docs/cell.md): pick = approach + vacuum + lift; place = the slowest robot's transport (its
carriage travel and its arm move run together) + a drape dwell that grows with the ply's area (+ a
team synchronisation allowance); return = carriage travel back + retract.
"""

from __future__ import annotations

import numpy as np

from ..inputs.cell import Cell
from ..model.instance import Instance, Option, Rail, Region
from ..motion.layout import robot_layout
from ..motion.timeline import carried_motions
from . import arm_model
from .analyze import Analysis, PlyAnalysis
from .grippers import GripperOption


def _robot_moves(cell: Cell, opt: GripperOption) -> list[tuple[float, float]]:
    """Per robot of the option: (carriage travel s, arm move s) from the table to the drop."""
    out = []
    for rid, a in zip(opt.robots, opt.axis_mm, strict=True):
        robot = cell.robot(rid)
        mine = [k for k, g in enumerate(opt.grippers) if cell.robot_of_gripper(g).id == rid]
        grip = np.mean([opt.grips[k]["position_mm"] for k in mine], axis=0)
        drop = np.mean([opt.drops[k]["position_mm"] for k in mine], axis=0)
        axis_s = abs(a - robot.table_axis_mm) / robot.axis.speed_mm_s
        arm = (drop - robot.axis.point(a)) - (grip - robot.axis.point(robot.table_axis_mm))
        out.append((axis_s, float(np.linalg.norm(arm)) / robot.arm_speed_mm_s))
    return out


def drape_s(cell: Cell, ply: PlyAnalysis, team: bool) -> float:
    t = cell.timing
    factor = 1.5 if ply.curvature.kind == "double" else 1.0
    return t.drape_base_s + t.drape_s_per_m2 * ply.area_mm2 * 1e-6 * factor + (t.team_sync_s if team else 0.0)


def model_motions(cell: Cell, opt: GripperOption) -> list[arm_model.Motion] | None:
    """Per robot of the option, its model's PTP times (``arm_model.motion``); None unless every robot
    of the option names a model."""
    robots = [cell.robot(rid) for rid in opt.robots]
    if any(r.model is None for r in robots):
        return None
    # the transport leg is the Cartesian carry the rig plays, timed by the joints along it
    motions = carried_motions(
        [robot_layout(r) for r in robots],
        list(opt.grips),
        list(opt.drops),
        {r.id: float(a) for r, a in zip(robots, opt.axis_mm, strict=True)},
    )
    return [motions[r.id] for r in robots]


def option_durations(
    cell: Cell, ply: PlyAnalysis, opt: GripperOption
) -> tuple[float, float, tuple[float, ...]]:
    """(pick_s, place_s, return_s per robot) of one gripper option.

    With robot models (docs/robots.md, "Timing of an option"): pick = the slowest robot's PTPs home ->
    approach -> grip, the vacuum, grip -> lift; place = its PTPs lift -> over the drop (E1 from the
    table to the drop) -> drop, then the drape; return = its own PTPs drop -> retreat -> home (E1 back).
    """
    return _durations(cell, ply, opt, model_motions(cell, opt))


def _durations(
    cell: Cell, ply: PlyAnalysis, opt: GripperOption, motions: list[arm_model.Motion] | None
) -> tuple[float, float, tuple[float, ...]]:
    """:func:`option_durations` from the option's model motions (None: the cell's fixed timing)."""
    t = cell.timing
    if motions is not None:
        pick = max(m.approach_s for m in motions) + t.vacuum_s + max(m.lift_s for m in motions)
        place = max(m.transport_s for m in motions) + drape_s(cell, ply, len(opt.robots) > 1)
        return round(pick, 6), round(place, 6), tuple(round(m.back_s, 6) for m in motions)
    moves = _robot_moves(cell, opt)
    pick = t.approach_s + t.vacuum_s + t.lift_s
    place = _transport_s(cell, opt, motions) + drape_s(cell, ply, len(opt.robots) > 1)
    returns = tuple(axis_s + t.retract_s for axis_s, _arm in moves)
    return round(pick, 6), round(place, 6), tuple(round(r, 6) for r in returns)


def transport_s(cell: Cell, opt: GripperOption) -> float:
    """The transport share of the place: the slowest robot's carriage travel or arm move."""
    return _transport_s(cell, opt, model_motions(cell, opt))


def _transport_s(cell: Cell, opt: GripperOption, motions: list[arm_model.Motion] | None) -> float:
    if motions is not None:
        return max(m.transport_s for m in motions)
    return max(max(axis_s, arm_s) for axis_s, arm_s in _robot_moves(cell, opt))


def payload_mm(ply: PlyAnalysis) -> float:
    """How far the held ply reaches out from its grippers: half its narrower horizontal extent (the
    grippers sit along the long side), an over-estimate for the workspace model to stay safe."""
    lo, hi = np.asarray(ply.bbox_mm[0]), np.asarray(ply.bbox_mm[1])
    return float(0.5 * min(hi[0] - lo[0], hi[1] - lo[1]))


def build_instance(analysis: Analysis) -> Instance:
    """The planners' view of an analysis: options with durations, precedence, regions, cell facts."""
    cell = analysis.cell
    options = []
    for ply in analysis.plies:
        opts = []
        for o in ply.gripper_options:
            # the carried motions once an option: they time both the place and its transport share
            motions = model_motions(cell, o)
            pick, place, ret = _durations(cell, ply, o, motions)
            opts.append(
                Option(
                    index=o.index,
                    robots=o.robots,
                    grippers=o.grippers,
                    kind=o.kind,
                    pick_s=pick,
                    place_s=place,
                    return_s=ret,
                    axis_mm=tuple(round(a, 3) for a in o.axis_mm),
                    gripper_type=o.gripper_type,
                    grips=o.grips,
                    drops=o.drops,
                    transport_s=round(min(place, _transport_s(cell, o, motions)), 6),
                    payload_mm=payload_mm(ply),
                    gripper_robots=tuple(cell.robot_of_gripper(g).id for g in o.grippers),
                )
            )
        options.append(tuple(opts))
    return Instance(
        name=analysis.name,
        robots=tuple(r.id for r in cell.robots),
        plies=tuple(p.id for p in analysis.plies),
        options=tuple(options),
        precedence=analysis.dependencies,
        table_axis_mm=tuple(r.table_axis_mm for r in cell.robots),
        regions=tuple(Region(p.bbox_mm[0], p.bbox_mm[1]) for p in analysis.plies),
        safety_distance_mm=cell.safety_distance_mm,
        axes_may_cross=cell.axes_may_cross,
        rails=tuple(
            Rail(
                tuple(map(float, r.axis.origin_mm)),
                tuple(map(float, r.axis.direction)),
                r.base_height_mm,
                float(r.axis.speed_mm_s),
                float(r.arm_speed_mm_s),
                float(cell.timing.retract_s),
                float(r.span_max_mm),
            )
            for r in cell.robots
        ),
        meta={
            "plybook": str(analysis.plybook_path) if analysis.plybook_path else None,
            "cell": str(cell.path) if cell.path else None,
        },
    )
