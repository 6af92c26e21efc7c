"""The workspace rule (core.checks.workspace): arms and what they carry keep the safety distance over time.

Hand-made cell: R1 on the rail at y = -2200, R2 at y = +2200, both pick at x = -1500. R1 carries ply
``far`` from the table to x = 2000 and passes x = 0 on its way; R2 drapes ply ``near`` at x = 0,
y = 300. The drop regions are 2 m apart, so the old region rule lets R1 carry ``far`` while R2 drapes
``near``; the arms would meet over x = 0 (R1's gripper at y ≈ 0 passes 300 mm from R2's).
"""

from __future__ import annotations

from dataclasses import replace

import pytest
from plyteam.core.checks.conflicts import region_violations, spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.checks.workspace import phase_conflicts, workspace_violations
from plyteam.core.model.instance import Instance, Option, Rail, Region
from plyteam.core.model.schedule import Schedule, cycle_actions
from plyteam.core.planning import solve

RAILS = (
    Rail((-2000.0, -2200.0, 0.0), (1.0, 0.0, 0.0), 1000.0),
    Rail((-2000.0, 2200.0, 0.0), (1.0, 0.0, 0.0), 1000.0),
)


def _option(
    robot: str, grip: tuple, drop: tuple, axis: float, place: float, transport: float, ret: float
) -> Option:
    g = f"{robot}.G1"
    return Option(
        0,
        (robot,),
        (g,),
        "single",
        1.0,
        place,
        (ret,),
        axis_mm=(axis,),
        grips=({"gripper": g, "position_mm": list(grip)},),
        drops=({"gripper": g, "position_mm": list(drop)},),
        transport_s=transport,
        payload_mm=100.0,
    )


def cell(workspace_model: bool) -> Instance:
    far = _option("R1", (-1500, -150, 900), (2000, 0, 1800), 4000.0, 10.0, 8.0, 8.0)
    near = _option("R2", (-1500, 150, 900), (0, 300, 1800), 2000.0, 12.0, 2.0, 4.0)
    return Instance(
        "crossing",
        ("R1", "R2"),
        ("far", "near"),
        ((far,), (near,)),
        (),
        table_axis_mm=(500.0, 500.0),
        regions=(Region((1700, -300, 1700), (2300, 300, 1900)), Region((-300, 0, 1700), (300, 600, 1900))),
        safety_distance_mm=500.0,
        rails=RAILS,
        workspace_model=workspace_model,
    )


def test_transport_space_forbids_an_overlap_the_region_rule_allowed():
    inst = cell(workspace_model=False)
    old = solve("optimal", inst, time_limit_s=5)
    # the region rule alone: R2 picks right after R1 and drapes `near` while R1 still carries `far`
    # far's own cycle (pick 1 + place 10 + return 8 = 19 s) with near's inside it: pick 1-2, place 2-14
    assert old.makespan_s == pytest.approx(19.0)
    assert region_violations(inst, old) == [] and check_schedule(inst, old) == []
    crossing = workspace_violations(inst, old)
    # R1's carriage passes x = 0 at 1 + 8 * 1500 / 3500 = 4.4 s, while R2 drapes there (from 4 s on)
    assert any("R1 carries far while R2 drapes near" in line for line in crossing)

    safe = solve("optimal", replace(inst, workspace_model=True), time_limit_s=5)
    assert check_schedule(inst, safe) == [] and workspace_violations(inst, safe) == []
    assert spatial_violations(replace(inst, workspace_model=True), safe) == []
    assert (
        old.makespan_s < safe.makespan_s <= 19.0 + 17.0
    )  # the overlap was the gain; never worse than in turn


def test_envelopes_see_the_crossing_but_not_far_apart_phases():
    pairs = {(a[:4], b[:4]) for a, b in phase_conflicts(cell(True))} | {
        (b[:4], a[:4]) for a, b in phase_conflicts(cell(True))
    }
    assert (("far", 0, "R1", "transport"), ("near", 0, "R2", "drape")) in pairs
    # R1 draping at x = 2000 is 2 m from R2 draping at x = 0
    assert (("far", 0, "R1", "drape"), ("near", 0, "R2", "drape")) not in pairs


def test_independent_check_measures_the_arms_not_the_boxes():
    inst = cell(True)
    # R2 drapes `near` only after R1 is back home: far apart in time, nothing to report
    pick_f, place_f, ret_f = cycle_actions(inst, "far", 0, 0.0)
    pick_n, place_n, ret_n = cycle_actions(inst, "near", 0, ret_f[0].end_s)
    apart = Schedule("hand", (pick_f, place_f, *ret_f, pick_n, place_n, *ret_n))
    assert check_schedule(inst, apart) == [] and workspace_violations(inst, apart) == []


@pytest.mark.slow
@pytest.mark.java
def test_enhsp_parallel_model_respects_the_workspace_rule():
    inst = cell(workspace_model=True)
    plan = solve("parallel", inst, time_limit_s=30)
    assert check_schedule(inst, plan) == [] and workspace_violations(inst, plan) == []
    # the combined step "R1 carries far while R2 places near" is not in the model any more
    free = solve("parallel", cell(workspace_model=False), time_limit_s=30)
    assert plan.makespan_s > free.makespan_s
