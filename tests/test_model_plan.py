"""The typed plan document (core/model/plan.py): one way in (Plan.from_json), one way out (to_json).

The round trip is held against what the planners really write: every sample plybook planned by the
CLI with the traditional and the parallel (ENHSP) approach, read back typed and dumped, is the file
that was written, key for key and number for number.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.cli.main import main
from plyteam.core.model.kinds import ActionKind, MotionOutcome
from plyteam.core.model.plan import (
    AxisMove,
    Drop,
    Grip,
    MotionCheck,
    Plan,
    SafetyCheck,
    intrinsic_problems,
    read_plan,
    schedule_of,
    typed,
    validate,
    write_plan,
)

SAMPLES = Path(__file__).resolve().parent.parent / "samples"

GRIP = {
    "gripper": "R1.G1",
    "uv_mm": [95.0, 400.0],
    "angle_deg": 90.0,
    "position_mm": [-3205.0, 0.0, 900.0],
    "normal": [0.0, 0.0, 1.0],
    "direction": [0.0, 1.0, 0.0],
}
DROP = {
    "gripper": "R1.G1",
    "uv_mm": [95.0, 400.0],
    "position_mm": [295.0, -0.001, 1800.049],
    "normal": [0.0, -2e-06, 1.0],
    "direction": [0.0, 1.0, 2e-06],
    "bend_radius_mm": 996.07,
}
COMMON = {"ply": "A", "option": 0, "robots": ["R1"], "grippers": ["R1.G1"]}
HAND = {
    "schema": "plyteam.plan/2",
    "name": "hand",
    "approach": "traditional",
    "plybook": "book/plybook.json",
    "cell": None,
    "makespan_s": 30,
    "robots": ["R1"],
    "plies": ["A"],
    "precedence": [],
    "assignment": {"A": 0},
    "actions": [
        {**COMMON, "kind": "pick", "start_s": 0.0, "end_s": 5.5, "grips": [GRIP]},
        {
            **COMMON,
            "kind": "place",
            "start_s": 5.5,
            "end_s": 20.0,
            "axis": {"R1": {"from_mm": 500.0, "to_mm": 2295.0}},
            "drops": [DROP],
        },
        {**COMMON, "kind": "return", "start_s": 20.0, "end_s": 30},
    ],
    "planner": {"engine": "none", "status": "baseline", "wall_s": 0.001, "order": "plybook order"},
    "checks": {
        "schedule": "ok",
        "motion": {"verified": False, "outcome": "not run", "collisions": None},
        "future": {"x": 1},
    },
    "requested_approach": "simple",
}


def _text(doc: dict) -> str:
    """Key order aside, the exact JSON (an int stays an int, 1e-06 stays 1e-06)."""
    return json.dumps(doc, sort_keys=True)


def test_a_hand_made_plan_is_typed_field_by_field(tmp_path):
    plan = Plan.from_json(HAND)
    pick, place, ret = plan.actions
    assert [a.kind for a in plan.actions] == [ActionKind.PICK, ActionKind.PLACE, ActionKind.RETURN]
    assert pick.grips == (
        Grip("R1.G1", (95.0, 400.0), 90.0, (-3205.0, 0.0, 900.0), (0, 0, 1.0), (0, 1.0, 0)),
    )
    assert place.drops == (
        Drop(
            "R1.G1", (295.0, -0.001, 1800.049), (0.0, -2e-06, 1.0), (0.0, 1.0, 2e-06), (95.0, 400.0), 996.07
        ),
    )
    assert place.axis == {"R1": AxisMove(500.0, 2295.0)} and ret.axis == {} and ret.poses == ()
    assert pick.poses == pick.grips and place.poses == place.drops
    assert plan.planner.engine == "none" and plan.planner.facts == {"order": "plybook order"}
    assert plan.planner.lower_bound_s is None and plan.planner.validated_by == ()
    assert plan.checks.motion.outcome is MotionOutcome.NOT_RUN and plan.checks.other == {"future": {"x": 1}}
    assert plan.requested_approach == "simple" and plan.extra == {}
    assert plan.resolve(tmp_path / "p.json", "plybook") == (tmp_path / "book" / "plybook.json").resolve()
    assert plan.resolve(tmp_path / "p.json", "cell") is None
    assert plan.lane("R1") == list(plan.actions) and plan.action(ActionKind.PLACE, "A") is place
    assert intrinsic_problems(plan) == [] == intrinsic_problems(HAND)
    # the same document out, key for key: nothing added (no "from_ply", no "baseline"), nothing lost
    assert _text(plan.to_json()) == _text(HAND)
    assert schedule_of(plan).actions[1].kind is ActionKind.PLACE and schedule_of(plan) == schedule_of(HAND)


def test_first_plies_keeps_their_actions_and_a_trip_starts_at_the_table():
    two = json.loads(json.dumps(HAND))
    b = [{**a, "ply": "B", "start_s": a["start_s"] + 30, "end_s": a["end_s"] + 30} for a in two["actions"]]
    b[1]["from_ply"] = "A"  # hand-made, not a real trip: only what first_plies does with it matters
    two.update(plies=["B", "A"], actions=b + two["actions"], makespan_s=60)
    kept = Plan.from_json(two).first_plies(1)  # A is picked first (0 s), B at 30 s
    assert kept.plies == ("A",) and kept.makespan_s == 30 and [a.ply for a in kept.actions] == ["A"] * 3
    only_b = Plan.from_json({**two, "actions": b, "plies": ["B"]})
    assert only_b.first_plies(1) is only_b  # nothing left out
    assert Plan.from_json(two).first_plies(2).actions[1].from_ply == "A"


def test_a_typed_plan_is_written_validated(tmp_path):
    path = tmp_path / "p.json"
    write_plan(path, Plan.from_json(HAND))
    assert _text(json.loads(path.read_text())) == _text(HAND)
    assert _text(read_plan(path).to_json()) == _text(HAND)
    bad = Plan.from_json({**HAND, "makespan_s": -1})
    with pytest.raises(InputError, match=r"invalid plan at makespan_s: -1 is less than the minimum of 0"):
        write_plan(tmp_path / "bad.json", bad)
    assert not (tmp_path / "bad.json").exists()


#: checks.safety as plyteam plan writes it (core.planning.run.safety_verdict), by hand
SAFETY = {
    "verified": False,
    "workspace_model": True,
    "motion": False,
    "not_verified": ["motion check not run: not asked for (--no-verify)"],
}


def test_the_safety_verdict_and_the_requested_approach_are_typed():
    doc = {**HAND, "checks": {**HAND["checks"], "safety": SAFETY}}
    plan = Plan.from_json(doc)
    assert plan.checks.safety == SafetyCheck(
        False, True, False, ("motion check not run: not asked for (--no-verify)",)
    )
    assert plan.checks.other == {"future": {"x": 1}}  # safety is no longer an untyped extra
    assert plan.requested_approach == "simple"
    assert _text(plan.to_json()) == _text(doc)
    # patched typed, as the planner does: the document written is the hand-written one
    clean = SafetyCheck(True, True, True)
    made = dataclasses.replace(
        Plan.from_json(HAND),
        checks=dataclasses.replace(
            Plan.from_json(HAND).checks, motion=MotionCheck(True, "clean", 0), safety=clean
        ),
    )
    out = made.to_json()["checks"]
    assert out["motion"] == {"verified": True, "outcome": "clean", "collisions": 0}
    assert out["safety"] == {"verified": True, "workspace_model": True, "motion": True, "not_verified": []}
    assert list(out) == ["schedule", "motion", "safety", "future"]  # the order plyteam plan writes
    assert typed(doc) is not doc and typed(plan) is plan


def test_the_pose_keys_the_planner_does_not_write_are_typed_and_kept():
    """A drop's angle and a grip's bend (a plan edited by hand): typed, so the pose check reads them
    from the typed plan, and written back as they came."""
    doc = json.loads(json.dumps(HAND))
    doc["actions"][0]["grips"][0]["bend_radius_mm"] = 300.0
    doc["actions"][1]["drops"][0]["angle_deg"] = 12.5
    plan = Plan.from_json(doc)
    assert plan.actions[0].grips[0].bend_radius_mm == 300.0 and plan.actions[1].drops[0].angle_deg == 12.5
    assert Plan.from_json(HAND).actions[1].drops[0].angle_deg is None
    assert _text(plan.to_json()) == _text(doc)
    doc["actions"][1]["drops"][0]["angle_deg"] = "12.5"
    with pytest.raises(
        InputError, match=r"invalid plan at actions/1/drops/0/angle_deg: '12.5' is not of type"
    ):
        validate(doc, "p.json")
    doc["actions"][1]["drops"][0]["angle_deg"] = 12.5
    doc["actions"][0]["grips"][0]["bend_radius_mm"] = [300.0]
    with pytest.raises(InputError, match=r"invalid plan at actions/0/grips/0/bend_radius_mm"):
        validate(doc, "p.json")


@pytest.mark.slow
@pytest.mark.parametrize("sample", ["semicylinder", "dome", "wingskin"])
@pytest.mark.parametrize("approach", ["traditional", pytest.param("parallel", marks=pytest.mark.java)])
def test_every_sample_plan_round_trips(sample, approach, tmp_path):
    """Every sample, both approaches; the workspace model (its phase pairs and safety record) on one of
    them: it is what takes the time (201 s of the parallel dome's run), not what the round trip reads."""
    out = tmp_path / f"{sample}.{approach}.plan.json"
    workspace = [] if (sample, approach) == ("semicylinder", "parallel") else ["--no-workspace-model"]
    assert (
        main(
            [
                "plan",
                str(SAMPLES / sample / "plybook.json"),
                "--approach",
                approach,
                "--no-verify",
                *workspace,
                "--out",
                str(out),
            ]
        )
        == 0
    )
    written = json.loads(out.read_text())
    plan = read_plan(out)
    assert _text(plan.to_json()) == _text(written)
    again = tmp_path / "again.json"
    write_plan(again, plan)
    assert json.loads(again.read_text()) == written
    # typed as the planner meant it: a pick and a place per ply, each pose its own gripper's
    picks, places = plan.of_kind(ActionKind.PICK), plan.of_kind(ActionKind.PLACE)
    assert sorted(a.ply for a in picks) == sorted(plan.plies) == sorted(a.ply for a in places)
    for a in (*picks, *places):
        assert sorted(p.gripper for p in a.poses) == sorted(a.grippers)
    assert plan.checks.motion.outcome is MotionOutcome.NOT_RUN and plan.checks.motion.verified is False
    assert plan.checks.safety.workspace_model is not bool(workspace)
