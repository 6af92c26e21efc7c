"""The independent schedule check and the plan JSON contract, on hand-made instances."""

from __future__ import annotations

import json
from dataclasses import replace

import instance_helpers as helpers
import pytest
from plyteam.core.base.errors import InputError, PlanningError
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model import plan as planmod
from plyteam.core.model.instance import Instance, Option, Region
from plyteam.core.model.schedule import Schedule, cycle_actions

GRIP = {
    "gripper": "R1.G1",
    "uv_mm": [0.0, 0.0],
    "angle_deg": 0.0,
    "position_mm": [0.0, 0.0, 900.0],
    "normal": [0.0, 0.0, 1.0],
    "direction": [0.0, 1.0, 0.0],
}
DROP = {
    "gripper": "R1.G1",
    "position_mm": [500.0, 0.0, 1800.0],
    "normal": [0.0, 0.0, 1.0],
    "direction": [0.0, 1.0, 0.0],
    "bend_radius_mm": 1000.0,
}


def single(index: int, robot: str, pick=2.0, place=5.0, ret=3.0) -> Option:
    """A single-gripper option with the grip and drop poses the plan JSON carries."""
    return replace(
        helpers.single(index, robot, pick, place, ret, axis=1000.0),
        grips=(dict(GRIP, gripper=f"{robot}.G1"),),
        drops=(dict(DROP, gripper=f"{robot}.G1"),),
    )


def team(index: int) -> Option:
    return helpers.team(index, 3.0, 6.0, (3.0, 4.0), axes=(800.0, 2200.0))


@pytest.fixture
def inst() -> Instance:
    return Instance(
        name="three",
        robots=("R1", "R2"),
        plies=("A", "B", "C"),
        options=((single(0, "R1"), single(1, "R2")), (single(0, "R2"),), (team(0),)),
        precedence=(("A", "C"),),
        table_axis_mm=(-1500.0, -1500.0),
        regions=(Region((0, 0, 0), (1, 1, 1)),) * 3,
    )


def sequential(inst: Instance, choice: dict[str, int]) -> Schedule:
    t, actions = 0.0, []
    for ply in inst.plies:
        pick, place, rets = cycle_actions(inst, ply, choice[ply], t)
        actions += [pick, place, *rets]
        t = max(r.end_s for r in rets)
    return Schedule("sequential", tuple(actions))


def test_sequential_schedule_is_valid_and_makespan_adds_up(inst):
    s = sequential(inst, {"A": 0, "B": 0, "C": 0})
    assert check_schedule(inst, s) == []
    # A: 2+5+3, B: 2+5+3, C: 3+6+max(3,4)
    assert s.makespan_s == pytest.approx(10 + 10 + 13)


def test_precedence_violation_is_found(inst):
    pick_c, place_c, rets_c = cycle_actions(inst, "C", 0, 0.0)
    pick_a, place_a, rets_a = cycle_actions(inst, "A", 0, max(r.end_s for r in rets_c))
    pick_b, place_b, rets_b = cycle_actions(inst, "B", 0, max(r.end_s for r in rets_a))
    s = Schedule("bad", (pick_c, place_c, *rets_c, pick_a, place_a, *rets_a, pick_b, place_b, *rets_b))
    problems = check_schedule(inst, s)
    assert any(p.startswith("precedence: C placed") for p in problems), problems


def test_table_and_robot_overlaps_are_found(inst):
    # A by R1 and B by R2 picked at the same time: the table holds one ply at a time.
    pa, la, ra = cycle_actions(inst, "A", 0, 0.0)
    pb, lb, rb = cycle_actions(inst, "B", 0, 1.0)
    pc, lc, rc = cycle_actions(inst, "C", 0, 20.0)
    problems = check_schedule(inst, Schedule("bad", (pa, la, *ra, pb, lb, *rb, pc, lc, *rc)))
    assert any(p.startswith("table:") for p in problems), problems
    # Team ply C starting while R2 still returns from B: robot overlap.
    pb, lb, rb = cycle_actions(inst, "B", 0, 2.0)
    pc, lc, rc = cycle_actions(inst, "C", 0, 10.0)
    problems = check_schedule(inst, Schedule("bad", (pa, la, *ra, pb, lb, *rb, pc, lc, *rc)))
    assert any(p.startswith("R2:") and "overlaps" in p for p in problems), problems


def test_parallel_schedule_with_waiting_is_valid(inst):
    pa, la, ra = cycle_actions(inst, "A", 0, 0.0)  # R1 0..10
    pb, lb, rb = cycle_actions(inst, "B", 0, 2.0)  # R2 picks right after A leaves the table
    pc, lc, rc = cycle_actions(inst, "C", 0, 12.0)  # team once both are back (R2 at 12 s)
    s = Schedule("par", (pa, la, *ra, pb, lb, *rb, pc, lc, *rc))
    assert check_schedule(inst, s) == []
    assert s.makespan_s == pytest.approx(25.0)


def test_wrong_duration_missing_ply_and_location_errors(inst):
    s = sequential(inst, {"A": 0, "B": 0, "C": 0})
    acts = list(s.actions)
    acts[1] = replace(acts[1], end_s=acts[1].end_s - 1.0)  # place of A too short
    problems = check_schedule(inst, Schedule("bad", tuple(acts)))
    assert any("lasts" in p for p in problems)
    without_b = tuple(a for a in s.actions if a.ply != "B")
    problems = check_schedule(inst, Schedule("bad", without_b))
    assert "ply B is never picked" in problems and "ply B is never placed" in problems
    no_return = tuple(a for a in s.actions if not (a.kind == "return" and a.ply == "A"))
    problems = check_schedule(inst, Schedule("bad", no_return))
    assert any(p.startswith("R1:") for p in problems)


def test_unknown_option_and_robot_mismatch(inst):
    s = sequential(inst, {"A": 1, "B": 0, "C": 0})
    assert check_schedule(inst, s) == []
    acts = [replace(a, option=7) if a.ply == "A" else a for a in s.actions]
    assert any("unknown gripper option 7" in p for p in check_schedule(inst, Schedule("x", tuple(acts))))
    acts = [replace(a, robots=("R1",)) if a.ply == "A" and a.kind == "pick" else a for a in s.actions]
    assert any("differ from option" in p for p in check_schedule(inst, Schedule("x", tuple(acts))))


def test_plan_document_round_trip_and_schema(inst, tmp_path):
    s = sequential(inst, {"A": 0, "B": 0, "C": 0})
    s = Schedule("traditional", s.actions, {"engine": "none", "status": "ok", "wall_s": 0.01})
    path = tmp_path / "plan.json"
    doc = planmod.plan_document(
        inst,
        s,
        plan_path=path,
        plybook_path=tmp_path / "pb" / "plybook.json",
        baseline_makespan_s=s.makespan_s,
    )
    planmod.write_plan(path, doc)
    back = planmod.load_plan(path)
    assert back["makespan_s"] == pytest.approx(33.0)
    assert back["baseline"]["ratio"] == pytest.approx(1.0)
    assert planmod.resolve(back, path, "plybook") == (tmp_path / "pb" / "plybook.json").resolve()
    pick_a = next(a for a in back["actions"] if a["kind"] == "pick" and a["ply"] == "A")
    assert pick_a["grips"][0]["gripper"] == "R1.G1"
    place_c = next(a for a in back["actions"] if a["kind"] == "place" and a["ply"] == "C")
    assert place_c["axis"] == {
        "R1": {"from_mm": -1500.0, "to_mm": 800.0},
        "R2": {"from_mm": -1500.0, "to_mm": 2200.0},
    }


def test_invalid_schedule_is_refused_and_nothing_written(inst, tmp_path):
    s = sequential(inst, {"A": 0, "B": 0, "C": 0})
    broken = Schedule("x", tuple(a for a in s.actions if a.ply != "C"))
    with pytest.raises(PlanningError, match="ply C is never picked"):
        planmod.plan_document(inst, broken, plan_path=tmp_path / "p.json")
    assert not list(tmp_path.iterdir())


def test_load_plan_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match=r"bad\.json: malformed JSON at line 1"):
        planmod.load_plan(bad)
    bad.write_text(json.dumps({"schema": "plyteam.plan/0"}))
    with pytest.raises(InputError, match="expected 'plyteam.plan/1'"):
        planmod.load_plan(bad)
    with pytest.raises(InputError, match="no such plan file"):
        planmod.load_plan(tmp_path / "missing.json")


def test_atomic_write_leaves_no_partial_file(tmp_path):
    from plyteam.core.base import atomic

    target = tmp_path / "out.json"
    with pytest.raises(ValueError), atomic.atomic_path(target) as tmp:
        tmp.write_text("half")
        raise ValueError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError):
        atomic.write_json(target, {"x": float("nan")})
    assert list(tmp_path.iterdir()) == []


def test_instance_rejects_inconsistent_data():
    with pytest.raises(ValueError, match="unknown ply"):
        Instance("x", ("R1",), ("A",), ((single(0, "R1"),),), (("A", "Z"),))
    with pytest.raises(ValueError, match="unknown robot"):
        Instance("x", ("R1",), ("A",), ((single(0, "R2"),),), ())
    with pytest.raises(ValueError, match="one return duration per robot"):
        Option(0, ("R1", "R2"), ("R1.G1", "R2.G1"), "team", 1, 1, (1,))
