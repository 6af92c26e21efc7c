"""Spatial conflicts: detected in any schedule, enforced by the optimal approach."""

from __future__ import annotations

import pytest
from instance_helpers import R, box, single
from plyteam.core.checks import conflicts
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.instance import Instance
from plyteam.core.model.schedule import Schedule, cycle_actions
from plyteam.core.planning import solve
from plyteam.core.planning.random_instance import random_instance


def schedule(inst, rows):
    acts = []
    for ply, opt, start in rows:
        pick, place, rets = cycle_actions(inst, ply, opt, start)
        acts += [pick, place, *rets]
    return Schedule("hand", tuple(acts))


def test_region_pairs_respect_the_safety_distance():
    opts = (single(0, "R1", axis=0), single(1, "R2", axis=0))
    inst = Instance(
        "r",
        R,
        ("a", "b", "c"),
        (opts, opts, opts),
        (),
        regions=(box(0, 100), box(350, 400), box(1000, 1100)),
        safety_distance_mm=300.0,
    )
    assert conflicts.region_conflicts(inst) == [("a", "b")]  # 250 mm apart < 300; c is 600 mm away
    wider = Instance("r", R, inst.plies, inst.options, (), regions=inst.regions, safety_distance_mm=1000.0)
    assert set(conflicts.region_conflicts(wider)) == {("a", "b"), ("b", "c"), ("a", "c")}
    touching = Instance("r", R, ("a", "b"), (opts, opts), (), regions=(box(0, 100), box(100, 200)))
    assert conflicts.region_conflicts(touching) == [("a", "b")]  # same spot even with no safety distance


def test_region_violation_is_reported_and_sequential_is_clean():
    opts = (single(0, "R1", axis=0), single(1, "R2", axis=0))
    inst = Instance(
        "r", R, ("a", "b"), (opts, opts), (), regions=(box(0, 100), box(150, 300)), safety_distance_mm=100.0
    )
    parallel = schedule(inst, [("a", 0, 0.0), ("b", 1, 2.0)])
    assert check_schedule(inst, parallel) == []
    found = conflicts.spatial_violations(inst, parallel)
    assert len(found) == 1 and "region" in found[0] and "a" in found[0] and "b" in found[0]
    assert conflicts.summary(inst, parallel)["ok"] is False
    one_after_other = schedule(inst, [("a", 0, 0.0), ("b", 1, 12.0)])  # b's place starts as a's ends
    assert conflicts.spatial_violations(inst, one_after_other) == []
    best = solve("optimal", inst, time_limit_s=10)
    assert conflicts.spatial_violations(inst, best) == [] and check_schedule(inst, best) == []
    assert best.makespan_s == pytest.approx(2 + 2 + 10 + 4 + 8)  # b's place waits 8 s until a is down


def test_axis_crossing_is_detected_on_exact_trajectories():
    # R1 stands at 0, R2 at 1000 to pick. R1 dropping at 2000 must pass R2 unless R2 is further out.
    inst = Instance(
        "ax",
        R,
        ("a", "b"),
        ((single(0, "R1", axis=1800),), (single(0, "R2", axis=3000),)),
        (),
        table_axis_mm=(0.0, 1000.0),
        axes_may_cross=False,
    )
    alone = schedule(inst, [("a", 0, 0.0), ("b", 0, 16.0)])  # R1 goes out while R2 waits at 1000
    found = conflicts.axis_violations(inst, alone)
    assert len(found) == 1 and "R1" in found[0] and "forbids crossing" in found[0]
    crossing_ok = Instance(
        "ax", R, inst.plies, inst.options, (), table_axis_mm=inst.table_axis_mm, axes_may_cross=True
    )
    assert conflicts.axis_violations(crossing_ok, alone) == []
    # R2 leaves first and is always ahead: b picked at 0 (R2 moves 1000->3000 from 2 s to 12 s),
    # a picked at 2, placed 4..14 (R1 moves 0->1800): R1 is always a few hundred mm behind R2.
    ahead = schedule(inst, [("b", 0, 0.0), ("a", 0, 2.0)])
    assert conflicts.axis_violations(inst, ahead) == []
    assert conflicts.trajectory(inst, ahead, "R2")[:3] == [(0.0, 1000.0), (2.0, 1000.0), (12.0, 3000.0)]


@pytest.mark.slow
def test_optimal_keeps_the_carriage_order_when_crossing_is_forbidden():
    # R1 waits at the near end of the tool, R2 at the far end: drops must not interleave the wrong way
    inst = random_instance(
        8, 5, axes_may_cross=False, safety_distance_mm=200.0, table_axis_mm=(-600.0, 3600.0)
    )
    s = solve("optimal", inst, time_limit_s=10)
    assert check_schedule(inst, s) == []
    assert conflicts.spatial_violations(inst, s) == []
    assert s.planner["spatial"]["axis_pairs"] > 0


@pytest.mark.slow
def test_conflicts_make_the_optimum_longer_not_invalid():
    loose = random_instance(12, 2)
    tight = random_instance(12, 2, safety_distance_mm=800.0)
    a = solve("optimal", loose, time_limit_s=5)
    b = solve("optimal", tight, time_limit_s=5)
    assert conflicts.spatial_violations(tight, b) == []
    assert b.planner["spatial"]["region_pairs"] >= a.planner["spatial"]["region_pairs"]
    # every schedule of the tight instance is one of the loose instance too: never below its bound
    assert b.makespan_s >= a.planner["lower_bound_s"] - 2e-3


def test_crossing_the_model_cannot_rule_out_is_reported_not_hidden():
    # a can only be done by R1 and passes R2's table position: the conservative axis model keeps it
    # (no alternative) and says so; the exact check's verdict is carried in the planner facts
    inst = Instance(
        "ax",
        R,
        ("a", "b"),
        ((single(0, "R1", axis=1800),), (single(0, "R2", axis=3000),)),
        (),
        table_axis_mm=(0.0, 1000.0),
        axes_may_cross=False,
    )
    s = solve("optimal", inst, time_limit_s=5)
    assert check_schedule(inst, s) == []
    assert s.planner["spatial"]["options_crossing_unavoidably"] == ["a#0"]
    assert s.planner["spatial"]["violations"] == len(conflicts.spatial_violations(inst, s))
