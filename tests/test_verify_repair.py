"""The repair step of ``plyteam plan --verify`` (core.planning.repair): a plan whose motion collided keeps
its options and order and only delays what met. Hand-made cases, worked out by hand."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from plyteam.core.checks.conflicts import spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.instance import Instance, PhaseConflict, Region
from plyteam.core.model.schedule import Schedule
from plyteam.core.planning.repair import MARGIN_S, Unrepairable, repair
from test_verify_conflicts import FREE, either, hand, verified


def at(s: Schedule, kind: str, ply: str) -> float:
    return next(a.start_s for a in s.actions if a.kind == kind and a.ply == ply)


def test_the_robot_that_came_second_waits_out_the_pair_and_nothing_else_moves():
    # A by R1: pick 0-2, place 2-12; B by R2: pick 2-4, place 4-14: the two places collided
    s = hand(FREE, [("A", 0, 0.0, 2.0), ("B", 1, 2.0, 4.0)])
    apart = replace(FREE, phase_conflicts=(PhaseConflict("A", "transport", "B", "transport"),))
    assert spatial_violations(apart, s)
    fixed = repair(apart, s)
    # B keeps its pick (2-4) and holds B at the table until A's place is over, plus one frame
    assert at(fixed, "pick", "A") == 0 and at(fixed, "place", "A") == 2 and at(fixed, "pick", "B") == 2
    assert at(fixed, "place", "B") == pytest.approx(12 + MARGIN_S)
    assert fixed.makespan_s == pytest.approx(12 + MARGIN_S + 10 + 4)
    assert check_schedule(apart, fixed) == [] and spatial_violations(apart, fixed) == []
    assert {a.option for a in fixed.actions} == {a.option for a in s.actions}


def test_two_holds_that_met_at_the_table_no_longer_meet_once_picked_just_in_time():
    # A and B share a region, so their places may not overlap. R1 picked A first (0-2); R2 picked B
    # (2-4) and placed it first (4-14) while R1 held A at the table until 14: the two holds met there.
    # Picked just in time, A is picked 12-14: R1 waits parked, the holds no longer meet, nothing waits.
    box = Region((0.0, 0.0, 0.0), (100.0, 100.0, 10.0))
    shared = replace(FREE, regions=(box, box))
    s = hand(shared, [("A", 0, 0.0, 14.0), ("B", 1, 2.0, 4.0)])
    assert check_schedule(shared, s) == [] and spatial_violations(shared, s) == []
    holds = replace(shared, phase_conflicts=(PhaseConflict("A", "hold", "B", "hold"),))
    assert spatial_violations(holds, s)  # as planned, the pair is broken
    fixed = repair(holds, s)
    assert at(fixed, "pick", "B") == 2 and at(fixed, "place", "B") == 4
    assert at(fixed, "pick", "A") == 12 and at(fixed, "place", "A") == 14
    assert fixed.makespan_s == pytest.approx(28)
    assert check_schedule(holds, fixed) == [] and spatial_violations(holds, fixed) == []


def test_a_pick_moves_just_in_time_past_the_other_robots_pick():
    from plyteam.core.planning.repair import late_picks

    # R2 picks B at 0-2 but may place it only at 20; R1 picks A at 2-4 and places it at once (4-14)
    s = hand(FREE, [("B", 1, 0.0, 20.0), ("A", 0, 2.0, 2.0)])
    assert check_schedule(FREE, s) == []
    late = late_picks(s)
    # by hand: B's pick ends at its place (18-20), past A's (2-4, which ends at A's place: unmoved)
    assert at(late, "pick", "B") == 18 and at(late, "pick", "A") == 2
    assert [a.start_s for a in late.actions if a.kind != "pick"] == [
        a.start_s for a in s.actions if a.kind != "pick"
    ]
    assert check_schedule(FREE, late) == [] and late.makespan_s == s.makespan_s


def test_a_robot_that_picked_too_early_is_moved_behind_at_the_table():
    # B by R2 picked first (0-2) and held until A (by R1: picked 2-4, placed 4-14) is down, since B
    # lies on A; B placed 14-24. Found: A's transport meets B's hold. A's transport after B's hold
    # would need B placed before A, which precedence forbids; so B's hold follows A's transport: R2
    # picks B only once A's place is over (the table order turned round).
    inst = replace(FREE, precedence=(("A", "B"),))
    s = hand(inst, [("B", 1, 0.0, 14.0), ("A", 0, 2.0, 2.0)])
    assert check_schedule(inst, s) == []
    met = replace(inst, phase_conflicts=(PhaseConflict("A", "transport", "B", "hold"),))
    fixed = repair(met, s)
    # by hand: A keeps 2-4 / 4-14 / back at 18; B picked at 14 + a frame, placed 2 s later, back 14 s on
    assert at(fixed, "pick", "A") == 2 and at(fixed, "place", "A") == 4
    assert at(fixed, "pick", "B") == pytest.approx(14 + MARGIN_S)
    assert at(fixed, "place", "B") == pytest.approx(16 + MARGIN_S)
    assert fixed.makespan_s == pytest.approx(30 + MARGIN_S)
    assert check_schedule(met, fixed) == [] and spatial_violations(met, fixed) == []


def test_two_ply_trips_are_not_repaired():
    from plyteam.core.planning import solve
    from test_optimal_trips import instance as trips_instance

    inst = trips_instance()
    s = solve("optimal", inst, time_limit_s=5)
    assert any(a.from_ply for a in s.actions)  # the optimum carries two plies a trip
    with pytest.raises(Unrepairable, match="two-ply trips"):
        repair(inst, s)


def _meets_when_both_carry(doc: dict, _path: Path) -> dict:
    """A stand-in motion check: the robots meet whenever both carry or drape at once (two places of
    different robots overlapping), one collision range at the middle of each overlap."""
    places = [a for a in doc["actions"] if a["kind"] == "place"]
    hits = []
    for i, x in enumerate(places):
        for y in places[i + 1 :]:
            lo, hi = max(x["start_s"], y["start_s"]), min(x["end_s"], y["end_s"])
            if set(x["robots"]).isdisjoint(y["robots"]) and hi - lo > 1e-6:
                mid = round((lo + hi) / 2, 3)
                hits.append({"between": sorted([x["robots"][0], y["robots"][0]]), "time_s": [mid, mid]})
    return {"collisions": hits, "sample_s": 0.2}


def test_the_loop_repairs_instead_of_re_planning_and_keeps_the_gain(tmp_path):
    from plyteam.core.planning import solve

    six = Instance("six", ("R1", "R2"), tuple("ABCDEF"), tuple(either(2, 10, 4) for _ in range(6)), ())
    traditional = solve("traditional", six).makespan_s  # 6 cycles of 16 s, one robot at a time
    assert traditional == pytest.approx(96)
    doc = verified(six, _meets_when_both_carry, 4, tmp_path)
    v = doc["planner"]["verify"]
    assert v["outcome"] == "clean" and v["collisions"] == 0
    assert v["iterations"][1].get("repaired") is True and v["sequential_from_plan"] is None
    assert _meets_when_both_carry(doc, tmp_path)["collisions"] == []
    # places one after the other (6 x 10 s plus a frame between each), picks and returns beside them
    assert doc["makespan_s"] < 0.9 * traditional
    assert doc["makespan_s"] >= 6 * 10 + 5 * MARGIN_S - 1e-6


def test_a_two_ply_trip_plan_is_kept_when_clean_and_re_planned_one_ply_a_trip_when_it_collides(tmp_path):
    """--verify --two-per-trip: the first plan's trips are checked like any plan; the stand-in check
    here sees R1's arm touch the tool in every second place of a trip (one from the first ply's drop)."""
    from plyteam.core.planning.run import plan_instance
    from test_optimal_trips import instance as trips_instance

    inst = trips_instance()

    def clean(doc: dict, _path: Path) -> dict:
        return {"collisions": [], "sample_s": 0.2}

    doc = plan_instance(inst, approach="optimal", time_limit_s=5, two_per_trip=True, verify=True,
                        verify_check=clean, plan_path=tmp_path / "plan.json")  # fmt: skip
    v = doc["planner"]["verify"]
    assert v["outcome"] == "clean" and len(v["iterations"]) == 1
    assert v["iterations"][0]["trips"] >= 1 and any(a.get("from_ply") for a in doc["actions"])

    def trips_collide(doc: dict, _path: Path) -> dict:
        hits = [
            {"between": ["R1", "tool"], "time_s": [a["start_s"] + 0.5, a["start_s"] + 0.5]}
            for a in doc["actions"]
            if a.get("from_ply")
        ]
        return {"collisions": hits, "sample_s": 0.2}

    doc = plan_instance(inst, approach="optimal", time_limit_s=5, two_per_trip=True, verify=True,
                        verify_iterations=3, verify_check=trips_collide,
                        plan_path=tmp_path / "plan.json")  # fmt: skip
    v = doc["planner"]["verify"]
    assert v["outcome"] == "clean" and v["iterations"][0]["trips"] >= 1
    assert [it["trips"] for it in v["iterations"][1:]] == [0] * (len(v["iterations"]) - 1)
    assert not any(a.get("from_ply") for a in doc["actions"])
