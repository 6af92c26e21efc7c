"""The Gantt chart reads the typed plan (core/report/gantt.py): what each gripper carries and the two-ply
trips of a hand-made plan, worked out by hand, from the typed Plan and from its JSON alike."""

from __future__ import annotations

import pytest
from plyteam.core.model.plan import Plan, validate
from plyteam.core.report.gantt import carried, trips, write_gantt


def _act(kind, ply, robots, grippers, start, end, **extra):
    return {
        "kind": kind,
        "ply": ply,
        "robots": robots,
        "grippers": grippers,
        "start_s": start,
        "end_s": end,
    } | (extra)


#: R1 picks A on R1.G1 and B on R1.G2, places A, then B from A's drop (a two-ply trip); then both robots
#: lay C as a team, with gripper ids that name no robot (a team lists its grippers robot by robot)
DOC = {
    "schema": "plyteam.plan/2",
    "name": "hand",
    "approach": "optimal",
    "makespan_s": 50.0,
    "robots": ["R1", "R2"],
    "plies": ["A", "B", "C"],
    "precedence": [],
    "actions": [
        _act("pick", "A", ["R1"], ["R1.G1"], 0.0, 5.0),
        _act("pick", "B", ["R1"], ["R1.G2"], 5.0, 10.0),
        _act("place", "A", ["R1"], ["R1.G1"], 10.0, 20.0),
        _act("place", "B", ["R1"], ["R1.G2"], 20.0, 24.0, from_ply="A"),
        _act("return", "B", ["R1"], ["R1.G1", "R1.G2"], 24.0, 30.0),
        _act("pick", "C", ["R1", "R2"], ["left", "right"], 30.0, 35.0),
        _act("place", "C", ["R1", "R2"], ["left", "right"], 35.0, 45.0),
        _act("return", "C", ["R1"], ["left"], 45.0, 50.0),
        _act("return", "C", ["R2"], ["right"], 45.0, 50.0),
    ],
    "planner": {"engine": "cp-sat", "status": "feasible", "wall_s": 1.0},
}
CARRIED = [
    ("R1", "R1.G1", "A", 5.0, 20.0),  # from the end of A's pick to the end of its place
    ("R1", "R1.G2", "B", 10.0, 24.0),  # B rides along during A's place
    ("R1", "left", "C", 35.0, 45.0),
    ("R2", "right", "C", 35.0, 45.0),
]
TRIPS = [("R1", "A", "B", 0.0, 24.0)]  # from A's pick (the earlier) to the end of B's place from A's drop


@pytest.mark.parametrize("typed", [True, False], ids=["Plan", "JSON"])
def test_carried_and_trips_of_a_hand_made_plan(typed):
    validate(DOC, "hand")
    doc = Plan.from_json(DOC) if typed else DOC
    assert carried(doc) == CARRIED
    assert trips(doc) == TRIPS


def test_the_chart_is_drawn_from_the_typed_plan(tmp_path):
    out = tmp_path / "gantt.png"
    write_gantt(Plan.from_json(DOC), out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 1000
    assert [p.name for p in tmp_path.iterdir()] == ["gantt.png"]  # written atomically, nothing left over


def test_plan_trips_pairs_the_two_picks_with_the_place_from_the_first_drop():
    plan = Plan.from_json(DOC)
    (first, second, place), *more = plan.trips()
    assert more == []
    assert (first.kind, first.ply, first.start_s) == ("pick", "A", 0.0)
    assert (second.kind, second.ply, second.start_s) == ("pick", "B", 5.0)
    assert (place.kind, place.ply, place.from_ply, place.end_s) == ("place", "B", "A", 24.0)
    # a place from the drop of a ply the plan does not pick is no trip
    orphan = dict(DOC, actions=[a for a in DOC["actions"] if a["ply"] != "A"])
    assert Plan.from_json(orphan).trips() == []


def test_plan_actions_are_schedule_actions_compared_by_identity():
    from plyteam.core.model.schedule import Action

    a, b = (Plan.from_json(DOC).actions[0] for _ in range(2))
    assert isinstance(a, Action) and a.duration_s == 5.0
    assert a == a and a != b and len({a, b}) == 2  # the same fields, two actions (axis is a dict)
    assert a.schedule_action() == Action("pick", "A", ("R1",), ("R1.G1",), 0.0, 5.0)
