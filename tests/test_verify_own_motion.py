"""The verify loop acts on a robot's own motion (issue 20 items 4-5): a self contact or a joint
range/speed finding inside an option's motion drops that option and the re-plan lays the ply with
another; where the ply has no other, the loop stops unresolved with the finding named (robot, parts or
joint, time) in ``checks.motion``, the console and the safety verdict, never a silent pass.

Hand-made two-ply instances planned by the traditional planner (plybook order, first option left, one
ply at a time), so every time below is worked out by hand; their motion check is a stand-in *check
function* (a hand-made instance has no geometry for the real check to move). The real continuous check
runs on the KR 210 table-handshake plan, whose R2 folds its bar onto its turret while laying K4."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from plyteam.core.cli.commands.plan import summary_lines
from plyteam.core.model.instance import Instance, Option
from plyteam.core.model.plan import Plan, build_plan, read_plan, validate
from plyteam.core.planning import solve
from plyteam.core.planning.verify import outcome_line, verify_loop


def either(pick: float, place: float, ret: float) -> tuple[Option, Option]:
    """The ply can be handled by R1 (option 0) or by R2 (option 1), same durations."""
    return (
        Option(0, ("R1",), ("R1.G1",), "single", pick, place, (ret,)),
        Option(1, ("R2",), ("R2.G1",), "single", pick, place, (ret,)),
    )


# by hand, the traditional plan (option 0 = R1 for both): A pick 0-2, place 2-12, return 12-16;
# B pick 16-18, place 18-28, return 28-32
TWO = Instance("two", ("R1", "R2"), ("A", "B"), (either(2, 10, 4), either(2, 10, 4)), ())
# A only by R1
ALONE = Instance("alone", ("R1", "R2"), ("A", "B"), (either(2, 10, 4)[:1], either(2, 10, 4)), ())


def traditional(inst: Instance) -> Plan:
    return build_plan(inst, solve("traditional", inst), plan_path="plan.json")


def _acts(doc: dict, ply: str, robot: str) -> list[dict]:
    return [a for a in doc["actions"] if a.get("ply") == ply and a["robots"] == [robot]]


def folds_laying_a(doc: dict, _path: Path) -> dict[str, Any]:
    """R1 folds its wrist onto its turret whenever it carries A: one self contact at 6-8 s of its place
    (a property of that option's motion); nothing else ever touches."""
    report: dict[str, Any] = {"collisions": [], "self_contacts": [], "sample_s": 0.05}
    for a in _acts(doc, "A", "R1"):
        if a["kind"] == "place":
            t = a["start_s"]
            report["self_contacts"].append(
                {"robot": "R1", "time_s": [t + 4.0, t + 6.0], "parts_seen": ["R1_A5/R1_A1"]}
            )
    return report


def spins_picking_b(doc: dict, _path: Path) -> dict[str, Any]:
    """R1 turns A1 at 1.5 x its top speed in the first segment of its pick of B: the clearance check
    reports a speed finding at the segment's first key, the pick's start."""
    limits = [
        {
            "robot": "R1",
            "joint": "A1",
            "kind": "speed",
            "time_s": a["start_s"],
            "value": 175.188,
            "limit": 116.792,
            "unit": "deg/s",
        }
        for a in _acts(doc, "B", "R1")
        if a["kind"] == "pick"
    ]
    return {"collisions": [], "self_contacts": [], "limits": limits, "sample_s": 0.05}


def test_a_self_contact_inside_an_options_transport_drops_it_and_the_replan_uses_the_other(tmp_path):
    first = traditional(TWO).to_json()
    assert [a["robots"] for a in _acts(first, "A", "R1")] == [["R1"]] * 3  # R1 lays A at first
    doc, inst = verify_loop(TWO, traditional, tmp_path / "plan.json", check=folds_laying_a)
    v = doc.planner.verify
    assert v["outcome"] == "clean" and len(v["iterations"]) == 2
    it0 = v["iterations"][0]
    assert it0["self_contacts"] == 1 and it0["limits"] == 0
    assert it0["findings"] == [
        {
            "kind": "self contact",
            "finding": "self contact R1 at 6.000-8.000 s (R1_A5/R1_A1)",
            "robot": "R1",
            "time_s": [6.0, 8.0],
            "ply": "A",
            "option": 0,
        }
    ]
    assert it0["banned_options"] == [["A", 0]] and v["banned_options"] == [["A", 0]]
    # the re-plan: A by R2 (its option 1), B still by R1; one ply at a time, 2 cycles of 16 s
    out = doc.to_json()
    assert {a["robots"][0] for a in out["actions"] if a["ply"] == "A"} == {"R2"}
    assert {a["robots"][0] for a in out["actions"] if a["ply"] == "B"} == {"R1"}
    assert doc.makespan_s == pytest.approx(32.0, abs=0.01)
    assert [o.index for o in inst.options_of("A")] == [1]
    assert v["iterations"][1]["findings"] == [] and v["iterations"][1]["self_contacts"] == 0
    m = doc.checks.motion
    assert m.verified and str(m.outcome) == "clean" and m.reason is None
    validate(out, "plan.json")


def test_a_self_contact_in_a_plys_only_option_stops_unresolved_naming_robot_parts_and_time(tmp_path):
    doc, _ = verify_loop(ALONE, traditional, tmp_path / "plan.json", check=folds_laying_a)
    v = doc.planner.verify
    assert v["outcome"] == "unresolved" and len(v["iterations"]) == 1  # no re-plan can drop it
    assert v["iterations"][0]["banned_options"] == [] and v["self_contacts"] == 1
    named = "self contact R1 at 6.000-8.000 s (R1_A5/R1_A1) (in A's option 0, its only option left)"
    m = doc.checks.motion
    assert not m.verified and str(m.outcome) == "unresolved"
    assert m.collisions == 0 and m.self_contacts == 1 and m.reason == named
    assert outcome_line(doc) == (
        f"--verify: 1 self contact(s) / joint-limit finding(s) no other option removes remain, first {named}"
    )
    out = doc.to_json()
    validate(out, "plan.json")
    assert out["checks"]["motion"] == {
        "verified": False,
        "outcome": "unresolved",
        "collisions": 0,
        "self_contacts": 1,
        "reason": named,
    }
    lines = summary_lines(doc)
    assert any(ln.startswith("motion       NOT VERIFIED") and named in ln for ln in lines), lines


def test_the_safety_verdict_of_plyteam_plan_names_the_unresolved_self_contact(tmp_path):
    from plyteam.core.planning.run import plan_instance

    doc = plan_instance(ALONE, approach="traditional", verify=True, verify_iterations=3,
                        verify_check=folds_laying_a, plan_path=tmp_path / "plan.json")  # fmt: skip
    safety = doc["checks"]["safety"]
    assert safety["verified"] is False and safety["motion"] is False
    named = "self contact R1 at 6.000-8.000 s (R1_A5/R1_A1) (in A's option 0, its only option left)"
    assert f"motion check unresolved: {named}" in safety["not_verified"]


def test_a_joint_speed_finding_drops_the_option_whose_segment_it_starts(tmp_path):
    doc, _ = verify_loop(TWO, traditional, tmp_path / "plan.json", check=spins_picking_b)
    v = doc.planner.verify
    it0 = v["iterations"][0]
    # at 16 s R1's return of A ends and its pick of B begins: the segment from 16 s is B's pick
    assert it0["findings"] == [
        {
            "kind": "joint speed",
            "finding": "joint speed R1 A1 at 16.000 s: 175.188 deg/s, faster than its top speed 116.792 deg/s",
            "robot": "R1",
            "time_s": [16.0, 16.0],
            "ply": "B",
            "option": 0,
        }
    ]
    assert it0["limits"] == 1 and it0["banned_options"] == [["B", 0]]
    assert v["outcome"] == "clean" and len(v["iterations"]) == 2
    out = doc.to_json()
    assert {a["robots"][0] for a in out["actions"] if a["ply"] == "B"} == {"R2"}
    assert {a["robots"][0] for a in out["actions"] if a["ply"] == "A"} == {"R1"}
    assert doc.checks.motion.verified


def test_a_joint_speed_finding_in_a_plys_only_option_is_unresolved(tmp_path):
    only_b = Instance("b", ("R1", "R2"), ("A", "B"), (either(2, 10, 4), either(2, 10, 4)[:1]), ())
    doc, _ = verify_loop(only_b, traditional, tmp_path / "plan.json", check=spins_picking_b)
    m = doc.checks.motion
    assert str(m.outcome) == "unresolved" and not m.verified and m.limits == 1 and m.self_contacts is None
    assert m.reason == (
        "joint speed R1 A1 at 16.000 s: 175.188 deg/s, faster than its top speed 116.792 deg/s "
        "(in B's option 0, its only option left)"
    )


ROOT = Path(__file__).resolve().parents[1]
HANDSHAKE = ROOT / "tests" / "data" / "kr210_cell" / "table_handshake.plan.json"


def _kr210(k4_options: int) -> Instance:
    """K1 and K4 of tests/data/kr210_cell as its analysis gives them: K1 only by R1 (R1.G1), K4 by R2
    with R2.G1 (option 0) or R2.G3 (option 1); durations do not matter to the mapping."""
    k1 = (Option(0, ("R1",), ("R1.G1",), "single", 5, 15, (6,)),)
    k4 = tuple(Option(i, ("R2",), (g,), "single", 5, 16, (8,)) for i, g in enumerate(("R2.G1", "R2.G3")))
    return Instance("kr210", ("R1", "R2"), ("K1", "K4"), (k1, k4[:k4_options]), ())


@pytest.mark.slow
def test_the_real_continuous_check_of_the_kr210_handshake_drops_r2s_option_for_k4(tmp_path):
    """The real continuous check (core.checks.clearance, ~10 s CPU, run once and its report reused for
    the two instances) finds R2's bar on its A1 turret at 21.585-22.109 s, inside R2's place of K4
    (12.495-28.008 s): K4's option 0 is dropped where it has option 1, else the loop stops unresolved."""
    from plyteam.core.planning.verify import clearance_check

    handshake = read_plan(HANDSHAKE)
    reports: list[dict] = []

    def once(doc: dict, path: Path) -> dict:
        if not reports:
            reports.append(clearance_check(doc, path))
        return reports[0]

    doc, _ = verify_loop(_kr210(2), lambda _i: handshake, HANDSHAKE, max_iterations=0, check=once)
    it0 = doc.planner.verify["iterations"][0]
    assert it0["collisions"] == [] and it0["banned_options"] == [["K4", 0]]
    assert it0["findings"] == [
        {
            "kind": "self contact",
            "finding": "self contact R2 at 21.585-22.109 s (R2_beam/R2_A1)",
            "robot": "R2",
            "time_s": [21.585, 22.109],
            "ply": "K4",
            "option": 0,
        }
    ]
    assert str(doc.checks.motion.outcome) == "iteration-cap" and not doc.checks.motion.verified
    doc, _ = verify_loop(_kr210(1), lambda _i: handshake, HANDSHAKE, max_iterations=3, check=once)
    m = doc.checks.motion
    assert str(m.outcome) == "unresolved" and len(doc.planner.verify["iterations"]) == 1
    assert m.reason == (
        "self contact R2 at 21.585-22.109 s (R2_beam/R2_A1) (in K4's option 0, its only option left)"
    )
    assert len(reports) == 1
