"""Phase conflicts added by ``plyteam plan --verify``: kept by CP-SAT, the ENHSP left shift and model,
and flagged by the independent spatial check. Hand-made two-ply cases, worked out by hand."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from plyteam.core.checks.conflicts import spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.instance import Instance, Option, PhaseConflict
from plyteam.core.model.schedule import Schedule, cycle_actions
from plyteam.core.planning import solve
from plyteam.core.planning.decode import left_shift
from plyteam.core.planning.verify import map_collision


def either(pick: float, place: float, ret: float) -> tuple[Option, Option]:
    """The ply can be handled by R1 or by R2, same durations (no transport share known)."""
    return (
        Option(0, ("R1",), ("R1.G1",), "single", pick, place, (ret,)),
        Option(1, ("R2",), ("R2.G1",), "single", pick, place, (ret,)),
    )


FREE = Instance("two", ("R1", "R2"), ("A", "B"), (either(2, 10, 4), either(2, 10, 4)), ())
# the places (the whole place is transport here) of A and B may not overlap
APART = replace(FREE, phase_conflicts=(PhaseConflict("A", "transport", "B", "transport"),))


def hand(inst: Instance, rows: list[tuple[str, int, float, float]]) -> Schedule:
    acts = []
    for ply, opt, start, place_start in rows:
        pick, place, rets = cycle_actions(inst, ply, opt, start, place_start)
        acts += [pick, place, *rets]
    return Schedule("hand", tuple(acts))


# A by R1: pick 0-2, place 2-12, back 16; B by R2: pick 2-4, place 4-14, back 18 (the free optimum)
PARALLEL = [("A", 0, 0.0, 2.0), ("B", 1, 2.0, 4.0)]


def test_the_independent_check_flags_a_broken_phase_conflict_whoever_does_it():
    s = hand(FREE, PARALLEL)
    assert check_schedule(APART, s) == [] and spatial_violations(FREE, s) == []
    found = spatial_violations(APART, s)
    assert len(found) == 1 and found[0].startswith("verified: R1 transport A")
    # the robots swapped (R2 does A, R1 does B): the pair is by ply, so still flagged
    swapped = hand(FREE, [("A", 1, 0.0, 2.0), ("B", 0, 2.0, 4.0)])
    assert len(spatial_violations(APART, swapped)) == 1
    # B held at the table until A's place is over (12): clean
    assert spatial_violations(APART, hand(FREE, [("A", 0, 0.0, 2.0), ("B", 1, 2.0, 12.0)])) == []


def test_cp_sat_keeps_the_pair_apart_and_the_optimum_is_the_hand_one():
    free = solve("optimal", FREE, time_limit_s=10)
    assert free.makespan_s == pytest.approx(18, abs=0.02)
    s = solve("optimal", APART, time_limit_s=10)
    # by hand: B's place waits for A's to end (12): 12-22, back at 26; one robot alone needs 32
    assert s.makespan_s == pytest.approx(26, abs=0.02)
    assert check_schedule(APART, s) == [] and spatial_violations(APART, s) == []
    # the instance without the pair bounds the one with it
    assert free.makespan_s <= s.makespan_s


def test_left_shift_waits_out_the_other_robots_conflicting_phase():
    # the step order: A's cycle, B's pick, then B's place only after A's place (12)
    steps = hand(FREE, [("A", 0, 0.0, 2.0), ("B", 1, 2.0, 12.0)]).actions
    free = Schedule("p", tuple(left_shift(FREE, list(steps))))
    apart = Schedule("p", tuple(left_shift(APART, list(steps))))
    place_b = lambda s: next(a for a in s.actions if a.kind == "place" and a.ply == "B")  # noqa: E731
    assert place_b(free).start_s == pytest.approx(4)  # nothing keeps B waiting
    assert place_b(apart).start_s == pytest.approx(12)  # A's transport ends at 12
    assert spatial_violations(APART, apart) == [] and check_schedule(APART, apart) == []


@pytest.mark.slow
@pytest.mark.java
def test_enhsp_parallel_does_not_combine_the_pair():
    s = solve("parallel", APART, engine="enhsp-opt", time_limit_s=60)
    assert check_schedule(APART, s) == [] and spatial_violations(APART, s) == []
    assert s.makespan_s == pytest.approx(26)


def test_a_collision_maps_to_the_phases_of_both_robots_at_that_time():
    from plyteam.core.model.plan import plan_document

    doc = plan_document(FREE, hand(FREE, PARALLEL), plan_path="plan.json")
    # at 8 s R1 carries A (2-12) and R2 carries B (4-14)
    m = map_collision(FREE, doc, {"between": ["R1", "R2"], "time_s": [8.0, 8.5]}, 0.5)
    assert [(p.a, p.phase_a, p.b, p.phase_b) for p in m.pairs] == [("A", "transport", "B", "transport")]
    # at 3 s R2 picks B (2-4) while R1 carries A (from 2): transport/hold
    m = map_collision(FREE, doc, {"between": ["R1", "R2"], "time_s": [3.0, 3.0]}, 0.5)
    assert [(p.a, p.phase_a, p.b, p.phase_b) for p in m.pairs] == [("A", "transport", "B", "hold")]
    # a wider slack (keyframes rounded to frames) reaches A's hold (0-2) and B's transport (from 4) too
    m = map_collision(FREE, doc, {"between": ["R1", "R2"], "time_s": [3.0, 3.0]}, 1.5)
    assert len(m.pairs) == 4
    # R2 idle at the table after 18 s: nothing to separate
    m = map_collision(FREE, doc, {"between": ["R1", "R2"], "time_s": [30.0, 30.0]}, 0.5)
    assert m.pairs == () and "idle" in m.reason
    # an arm touching the tool is not a timing matter
    m = map_collision(FREE, doc, {"between": ["R1", "tool"], "time_s": [8.0, 8.0]}, 0.5)
    assert m.pairs == () and "tool" in m.reason


def test_an_arm_touching_the_tool_drops_that_option_where_the_ply_has_another():
    from plyteam.core.model.plan import plan_document

    doc = plan_document(FREE, hand(FREE, PARALLEL), plan_path="plan.json")
    # at 8 s R1 carries A with its option 0; A can also go with R2 (option 1)
    m = map_collision(FREE, doc, {"between": ["R1", "tool"], "time_s": [8.0, 8.0]}, 0.5)
    assert m.pairs == () and m.ban == ("A", 0)
    m = map_collision(FREE, doc, {"between": ["table", "R2"], "time_s": [13.0, 13.0]}, 0.5)
    assert m.ban == ("B", 1)  # R2 places B (4-14) then
    only = Instance("one", ("R1", "R2"), ("A", "B"), (either(2, 10, 4)[:1], either(2, 10, 4)[1:]), ())
    doc = plan_document(only, hand(only, [("A", 0, 0.0, 2.0), ("B", 1, 2.0, 4.0)]), plan_path="plan.json")
    m = map_collision(only, doc, {"between": ["R1", "tool"], "time_s": [8.0, 8.0]}, 0.5)
    assert m.ban is None and "only option" in m.reason
    m = map_collision(only, doc, {"between": ["R1", "tool"], "time_s": [40.0, 40.0]}, 0.5)
    assert m.ban is None and "handles no ply" in m.reason


def test_a_recurring_offender_is_kept_apart_from_that_phase_of_every_ply():
    from plyteam.core.planning.verify import generalize

    inst = Instance("four", ("R1", "R2"), ("A", "B", "C", "D"), tuple(either(2, 10, 4) for _ in range(4)), ())
    first = [PhaseConflict("A", "hold", "B", "transport")]
    assert generalize(inst, [first]) == []  # one pair says nothing about the other plies
    # the same plan's collisions with two plies: not yet a pattern of the re-plans
    assert generalize(inst, [[*first, PhaseConflict("C", "transport", "A", "hold")]]) == []
    # the next plan moved another ply's transport into A's hold: A's hold is kept from every transport
    implied = {
        (p.a, p.phase_a, p.b, p.phase_b)
        for p in generalize(inst, [first, [PhaseConflict("C", "transport", "A", "hold")]])
    }
    assert implied == {("A", "hold", q, "transport") for q in "BCD"}


@pytest.mark.slow
def test_verify_refuses_bad_settings_in_one_line(tmp_path):
    import subprocess
    import sys

    book = Path(__file__).resolve().parent.parent / "samples" / "semicylinder" / "plybook.json"
    for extra, says in ((["--verify-iterations", "-1"], "--verify-iterations -1: must be 0 or more"),):
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "plyteam.core",
                "plan",
                str(book),
                "--verify",
                "--out",
                str(tmp_path / "p.json"),
            ]
            + extra,
            capture_output=True,
            text=True,
        )
        assert r.returncode == 2 and says in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not (tmp_path / "p.json").exists()


def test_a_team_option_whose_robots_meet_is_dropped_where_the_ply_has_another():
    from plyteam.core.model.plan import plan_document

    both = Option(2, ("R1", "R2"), ("R1.G1", "R2.G1"), "team", 2, 10, (4, 4))
    inst = Instance("team", ("R1", "R2"), ("T",), ((*either(2, 10, 4), both),), ())
    doc = plan_document(inst, hand(inst, [("T", 2, 0.0, 2.0)]), plan_path="plan.json")
    m = map_collision(inst, doc, {"between": ["R1", "R2"], "time_s": [5.0, 5.0]}, 0.5)
    assert m.pairs == () and m.ban == ("T", 2)
    alone = Instance("team", ("R1", "R2"), ("T",), ((both,),), ())
    m = map_collision(alone, doc, {"between": ["R1", "R2"], "time_s": [5.0, 5.0]}, 0.5)
    assert m.ban is None and "only option" in m.reason


def _meets_when_both_work(doc: dict, _path: Path) -> dict:
    """A stand-in motion check for a cell whose robots meet whenever both move at once (two plies'
    actions by different robots overlapping in time): one collision range at the middle of every such
    overlap, as the real check reports them. Only a plan of one ply at a time is clean."""
    acts = [a for a in doc["actions"] if a.get("ply")]
    hits = []
    for i, x in enumerate(acts):
        for y in acts[i + 1 :]:
            lo, hi = max(x["start_s"], y["start_s"]), min(x["end_s"], y["end_s"])
            if x["ply"] != y["ply"] and set(x["robots"]).isdisjoint(y["robots"]) and hi - lo > 1e-6:
                mid = round((lo + hi) / 2, 3)
                hits.append({"between": sorted([x["robots"][0], y["robots"][0]]), "time_s": [mid, mid]})
    return {"collisions": hits, "sample_s": 0.2}


@pytest.mark.slow
def test_the_loop_ends_clean_one_ply_at_a_time_where_the_learnt_pairs_never_catch_up(tmp_path):
    from plyteam.core.model.plan import Plan, build_plan
    from plyteam.core.planning.verify import verify_loop

    six = Instance("six", ("R1", "R2"), tuple("ABCDEF"), tuple(either(2, 10, 4) for _ in range(6)), ())

    def optimal(inst: Instance) -> Plan:
        return build_plan(inst, solve("optimal", inst, time_limit_s=5), plan_path="plan.json")

    def traditional(inst: Instance) -> Plan:
        return build_plan(inst, solve("traditional", inst), plan_path="plan.json")

    run = dict(max_iterations=2, check=_meets_when_both_work)
    # without the fallback (the loop as it was): two re-plans of learnt pairs still collide
    doc, _ = verify_loop(six, optimal, tmp_path / "plan.json", **run)
    v = doc.planner.verify
    assert v["outcome"] == "iteration-cap" and v["collisions"] > 0 and v["sequential_from_plan"] is None
    # with it: the first re-plan learns and takes the workspace rule, the last one runs the plies one at
    # a time, its check is clean, and the cost is the traditional makespan (6 cycles of 16 s)
    doc, _ = verify_loop(six, optimal, tmp_path / "plan.json", sequential=traditional, **run)
    v = doc.planner.verify
    assert v["outcome"] == "clean" and v["collisions"] == 0
    assert v["workspace_rule_from_plan"] == 1 and v["sequential_from_plan"] == 2
    assert [bool(it.get("sequential")) for it in v["iterations"]] == [False, False, True]
    assert _meets_when_both_work(doc.to_json(), tmp_path)["collisions"] == []
    assert doc.makespan_s == pytest.approx(6 * 16, abs=0.02)
    assert doc.requested_approach == "optimal"


def verified(inst: Instance, check, iterations: int, tmp_path: Path) -> dict:
    """``plyteam plan --verify`` of ``inst`` by the optimal approach with a stand-in motion check."""
    from plyteam.core.planning.run import plan_instance

    return plan_instance(inst, approach="optimal", time_limit_s=5, verify=True, verify_iterations=iterations,
                         verify_check=check, plan_path=tmp_path / "plan.json")  # fmt: skip


@pytest.mark.slow
def test_the_one_at_a_time_fallback_plans_without_the_dropped_options(tmp_path):
    """plyteam plan --verify's own fallback (core.planning.run): the traditional plan of what is left.
    The stand-in check: R1 touches the tool whenever it lays A (option 0, so that option is dropped),
    and the robots meet whenever both work; the traditional baseline of the full instance lays A with
    R1, so a fallback that reused it would lay A with the dropped option."""

    six = Instance("six", ("R1", "R2"), tuple("ABCDEF"), tuple(either(2, 10, 4) for _ in range(6)), ())
    assert next(a for a in solve("traditional", six).actions if a.ply == "A").option == 0

    def check(doc: dict, path: Path) -> dict:
        report = _meets_when_both_work(doc, path)
        for a in doc["actions"]:
            if a.get("ply") == "A" and a["robots"] == ["R1"]:
                mid = round((a["start_s"] + a["end_s"]) / 2, 3)
                report["collisions"].append({"between": ["R1", "tool"], "time_s": [mid, mid]})
        return report

    doc = verified(six, check, 2, tmp_path)
    v = doc["planner"]["verify"]
    assert v["outcome"] == "clean" and v["sequential_from_plan"] == 2
    assert ["A", 0] in v["banned_options"]
    assert {a["robots"][0] for a in doc["actions"] if a.get("ply") == "A"} == {"R2"}
    assert check(doc, tmp_path)["collisions"] == []


def test_two_plies_that_met_in_two_plans_are_kept_apart_whole():
    from plyteam.core.planning.verify import ply_pairs

    once = [PhaseConflict("A", "hold", "B", "transport")]
    assert ply_pairs([once]) == []
    again = [PhaseConflict("B", "drape", "A", "return")]  # other phases of the same two plies
    whole = {(p.a, p.phase_a, p.b, p.phase_b) for p in ply_pairs([once, again])}
    phases = ("hold", "transport", "drape", "return")
    assert whole == {("A", x, "B", y) for x in phases for y in phases}
    assert ply_pairs([once, [PhaseConflict("A", "hold", "C", "transport")]]) == []  # another ply


def _clean(doc: dict, _path: Path) -> dict:
    """A stand-in motion check for a cell where nothing ever meets: every plan is clean."""
    return {"collisions": [], "sample_s": 0.2}


@pytest.mark.slow
def test_a_clean_plan_longer_than_one_ply_at_a_time_gives_way_to_it(tmp_path):
    """The loop's clean plan is no gain where laying the plies one by one is shorter (the dome on the
    KR 210 cell: 349.51 s verified against 347.97 s one at a time): that plan, checked like any other,
    is the answer, recorded as one more iteration; a clean plan shorter than it is kept unchecked again."""
    from plyteam.core.cli.commands.plan import summary_lines
    from plyteam.core.model.plan import Plan, build_plan
    from plyteam.core.planning.verify import verify_loop

    six = Instance("six", ("R1", "R2"), tuple("ABCDEF"), tuple(either(2, 10, 4) for _ in range(6)), ())

    def traditional(inst: Instance) -> Plan:
        return build_plan(inst, solve("traditional", inst), plan_path="plan.json")

    def late(inst: Instance) -> Plan:  # a valid plan, every action 30 s later than one at a time
        base = solve("traditional", inst)
        shifted = tuple(replace(a, start_s=a.start_s + 30.0, end_s=a.end_s + 30.0) for a in base.actions)
        return build_plan(inst, Schedule("parallel", shifted), plan_path="plan.json")

    def optimal(inst: Instance) -> Plan:
        return build_plan(inst, solve("optimal", inst, time_limit_s=5), plan_path="plan.json")

    run = dict(max_iterations=2, check=_clean, sequential=traditional)
    doc, _ = verify_loop(six, late, tmp_path / "plan.json", **run)
    v = doc.planner.verify
    assert v["outcome"] == "clean" and v["collisions"] == 0
    # six cycles of 16 s one at a time; the late plan 30 s more
    assert [it["makespan_s"] for it in v["iterations"]] == pytest.approx([6 * 16 + 30, 6 * 16], abs=0.02)
    assert [bool(it.get("sequential")) for it in v["iterations"]] == [False, True]
    assert doc.makespan_s == pytest.approx(6 * 16, abs=0.02) and doc.requested_approach == "parallel"
    assert summary_lines(doc)[0].startswith(
        "six: traditional plan (none, baseline) (parallel asked), 6 plies"
    )
    # two robots at once: shorter than one at a time, kept after its one check
    doc, _ = verify_loop(six, optimal, tmp_path / "plan.json", **run)
    v = doc.planner.verify
    assert len(v["iterations"]) == 1 and doc.makespan_s < 6 * 16 - 1.0
