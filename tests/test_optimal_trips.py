"""Two plies per trip: a hand-made case where it is optimal, the schedule check's rules, plan versions.

The cell (one robot R1 on a rail along X, table at carriage 0, three grippers G1..G3; axis 500 mm/s,
arm 1000 mm/s, retract 1 s; every drop at the same arm pose relative to the shoulder, so a move between
two drops is the carriage travel alone):

=====  =======  ======  ==========  =====  =====  ======  ======
ply    gripper  axis    transport   drape  pick   place   return
=====  =======  ======  ==========  =====  =====  ======  ======
A      G1       2000    4           3      2      7       5
B      G1, G3   1000    2           2      2      4       3
C      G2       2500    5           3      2      8       6
=====  =======  ======  ==========  =====  =====  ======  ======

``return = travel + retract``; ``place = transport + drape``. C lies on A (A before C).

A place from the drop of X to Y lasts ``retract + |axis_X − axis_Y| / 500 + drape_Y`` (the path via the
table, ``return_X + place_Y``, is always longer here): A→C 1+1+3 = 5, C→A 1+1+3 = 5, A→B 1+2+2 = 5,
B→A 1+2+3 = 6, B→C 1+3+3 = 7, C→B 1+3+2 = 6.

One robot never waits (the table is its own), so a sequence of trips costs the sum of its trips:
* one ply per trip: A 2+7+5 = 14, B 2+4+3 = 9, C 2+8+6 = 16 → **39 s**;
* {A, C} (A placed first, C lies on it): 2+2+7+5+6 = 22, + B alone 9 → **31 s**;
* {A, B}: A first 2+2+7+5+3 = 19, B first 2+2+4+6+5 = 19, + C alone 16 → 35 s;
* {B, C}: B first 2+2+4+7+6 = 21, C first 2+2+8+6+3 = 21, + A alone (before) 14 → 35 s;
* three plies in one trip: not allowed (a robot holds at most two).
So the optimum is 31 s with the trip {A, C}; ``brute_force`` enumerates the same independently of the
model (its durations are the table above, typed in, not computed by the planner).
"""

from __future__ import annotations

import itertools
import json
from dataclasses import replace

import pytest
from plyteam.core.analysis.trips import trip_model
from plyteam.core.base.errors import InputError
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.instance import Instance, Option, Rail
from plyteam.core.model.plan import load_plan, plan_document
from plyteam.core.model.schedule import Action, Schedule
from plyteam.core.planning import cpsat
from plyteam.core.planning.bounds import lower_bound, trip_cover
from plyteam.core.report.gantt import carried

RAIL = Rail((0.0, -1000.0, 0.0), (1.0, 0.0, 0.0), 1000.0, 500.0, 1000.0, 1.0, 1000.0)
AXIS = {"A": 2000.0, "B": 1000.0, "C": 2500.0}


def _opt(index: int, gripper: str, ply: str, transport: float, drape: float, ret: float) -> Option:
    a = AXIS[ply]
    pose = {"gripper": gripper, "position_mm": [a, 0.0, 800.0], "normal": [0, 0, 1], "direction": [1, 0, 0]}
    grip = {
        "gripper": gripper,
        "uv_mm": [0.0, 0.0],
        "angle_deg": 0.0,
        "position_mm": [0.0, 0.0, 900.0],
        "normal": [0, 0, 1],
        "direction": [1, 0, 0],
    }
    return Option(
        index,
        ("R1",),
        (gripper,),
        "single",
        2.0,
        transport + drape,
        (ret,),
        (a,),
        grips=(grip,),
        drops=(pose,),
        transport_s=transport,
        payload_mm=100.0,
    )


def instance(two_per_trip: bool = True) -> Instance:
    return Instance(
        "trips",
        ("R1",),
        ("A", "B", "C"),
        (
            (_opt(0, "R1.G1", "A", 4, 3, 5),),
            (_opt(0, "R1.G1", "B", 2, 2, 3), _opt(1, "R1.G3", "B", 2, 2, 3)),
            (_opt(0, "R1.G2", "C", 5, 3, 6),),
        ),
        (("A", "C"),),
        table_axis_mm=(0.0,),
        rails=(RAIL,),
        two_per_trip=two_per_trip,
    )


SOLO = {"A": 14.0, "B": 9.0, "C": 16.0}
#: (first placed, second placed) -> trip duration; only pairs on distinct grippers
TRIP = {
    ("A", "C"): 22.0,
    ("C", "A"): 22.0,
    ("A", "B"): 19.0,
    ("B", "A"): 19.0,
    ("B", "C"): 21.0,
    ("C", "B"): 21.0,
}


def brute_force() -> float:
    """Every sequence of trips (one or two plies each, every place order) keeping A placed before C."""
    best = float("inf")
    for order in itertools.permutations("ABC"):
        for cut in itertools.product((False, True), repeat=2):  # cut[k]: order[k], order[k+1] share a trip
            if all(cut):
                continue  # three plies in one trip
            trips, k = [], 0
            while k < 3:
                if k < 2 and cut[k]:
                    trips.append((order[k], order[k + 1]))
                    k += 2
                else:
                    trips.append((order[k],))
                    k += 1
            placed = [p for t in trips for p in t]
            if placed.index("A") > placed.index("C"):
                continue
            best = min(best, sum(SOLO[t[0]] if len(t) == 1 else TRIP[t] for t in trips))
    return best


def test_the_drop_to_drop_places_are_the_hand_figures():
    inst = instance()
    m = trip_model(inst)
    o = {p: inst.options_of(p)[0] for p in inst.plies}
    b3 = inst.option("B", 1)
    got = {
        (x, y): m.second_place_s(x, ox, y, oy)
        for (x, ox), (y, oy) in itertools.permutations((("A", o["A"]), ("B", b3), ("C", o["C"])), 2)
    }
    assert got == {("A", "C"): 5, ("C", "A"): 5, ("A", "B"): 5, ("B", "A"): 6, ("B", "C"): 7, ("C", "B"): 6}
    assert not m.can_share("A", o["A"], "B", o["B"])  # both on G1


def test_two_per_trip_is_optimal_and_matches_brute_force():
    assert brute_force() == 31.0
    inst = instance()
    s = cpsat.solve(inst, time_limit_s=10)
    assert check_schedule(inst, s) == []
    assert s.makespan_s == pytest.approx(31.0, abs=1e-6)
    second = [a for a in s.actions if a.from_ply]
    assert [(a.from_ply, a.ply) for a in second] == [("A", "C")]
    act = {(a.kind, a.ply): a for a in s.actions}
    # C is picked while A is held (both picks end before A's place), and A has no return of its own
    assert act["pick", "C"].end_s <= act["place", "A"].start_s + 1e-9
    assert act["pick", "A"].end_s <= act["pick", "C"].start_s + 1e-9
    assert ("return", "A") not in act and ("return", "C") in act
    assert lower_bound(inst) <= 31.0 + 1e-9
    assert cpsat.lower_bound(inst, time_limit_s=2) <= 31.0 + 1e-9
    off = instance(two_per_trip=False)
    s1 = cpsat.solve(off, time_limit_s=10)
    assert s1.makespan_s == pytest.approx(39.0, abs=1e-6)
    assert lower_bound(off) > 31.0  # the one-ply bound is not a bound of the extended model
    assert check_schedule(off, s) != []  # a trip is refused where trips are off


def _act(kind, ply, start, end, gripper="R1.G1", option=0, from_ply=None):
    return Action(
        kind, ply, ("R1",), (gripper,) if kind != "return" else ("R1.G1",), start, end, option, from_ply
    )


def test_check_rejects_three_plies_and_two_on_one_gripper():
    inst = instance()
    # A on G1, C on G2, then B on G3: three plies held at once
    three = Schedule(
        "x",
        (
            _act("pick", "A", 0, 2),
            _act("pick", "C", 2, 4, "R1.G2"),
            _act("pick", "B", 4, 6, "R1.G3", 1),
            _act("place", "A", 6, 13),
            _act("place", "C", 13, 18, "R1.G2", from_ply="A"),
            _act("place", "B", 18, 24, "R1.G3", 1, from_ply="C"),
            _act("return", "B", 24, 27, option=1),
        ),
    )
    assert any("three plies" in p for p in check_schedule(inst, three))
    # A and B both on G1 (B's option 0)
    one_gripper = Schedule(
        "x",
        (
            _act("pick", "A", 0, 2),
            _act("pick", "B", 2, 4),
            _act("place", "A", 4, 11),
            _act("place", "B", 11, 16, from_ply="A"),
            _act("return", "B", 16, 19),
            _act("pick", "C", 19, 21, "R1.G2"),
            _act("place", "C", 21, 29, "R1.G2"),
            _act("return", "C", 29, 35),
        ),
    )
    problems = check_schedule(inst, one_gripper)
    assert any("R1.G1 already holds" in p for p in problems)
    # the same with B on G3 is a valid trip
    ok = Schedule(
        "x",
        (
            _act("pick", "A", 0, 2),
            _act("pick", "B", 2, 4, "R1.G3", 1),
            _act("place", "A", 4, 11),
            _act("place", "B", 11, 16, "R1.G3", 1, from_ply="A"),
            _act("return", "B", 16, 19, option=1),
            _act("pick", "C", 19, 21, "R1.G2"),
            _act("place", "C", 21, 29, "R1.G2"),
            _act("return", "C", 29, 35),
        ),
    )
    assert check_schedule(inst, ok) == []
    # a drop-to-drop place shorter than the move
    short = replace(ok, actions=tuple(replace(a, end_s=15.0) if a.from_ply else a for a in ok.actions))
    assert any("needs 5.000s" in p for p in check_schedule(inst, short))


def test_plan_v2_records_the_trip_and_v1_plans_still_load(tmp_path):
    inst = instance()
    s = cpsat.solve(inst, time_limit_s=10)
    path = tmp_path / "plan.json"
    doc = plan_document(inst, s, plan_path=path)
    assert doc["schema"] == "plyteam.plan/2"
    [place] = [a for a in doc["actions"] if a.get("from_ply")]
    assert (place["from_ply"], place["ply"]) == ("A", "C")
    assert place["axis"]["R1"] == {"from_mm": 2000.0, "to_mm": 2500.0}  # from A's drop, not the table
    path.write_text(json.dumps(doc))
    assert load_plan(path)["schema"] == "plyteam.plan/2"
    held = [(g, p) for _r, g, p, t0, t1 in carried(doc) if t0 < 4.0 < t1]  # during the second pick
    assert held == [("R1.G1", "A")]
    # a version-1 plan (one ply per trip) is still read; a version-1 plan with a trip is not valid
    v1 = plan_document(instance(False), cpsat.solve(instance(False), time_limit_s=5), plan_path=path)
    v1["schema"] = "plyteam.plan/1"
    path.write_text(json.dumps(v1))
    assert load_plan(path)["schema"] == "plyteam.plan/1"
    doc["schema"] = "plyteam.plan/1"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="invalid plan at actions"):
        load_plan(path)


@pytest.mark.slow
def test_a_sample_plan_with_trips_passes_the_plan_verification(tmp_path, capsys):
    from pathlib import Path

    from plyteam.core.checks.plan_check import verify
    from plyteam.core.planning.run import plan_plybook

    book = Path(__file__).resolve().parents[1] / "samples" / "semicylinder" / "plybook.json"
    out = tmp_path / "plan.json"
    doc = plan_plybook(book, approach="optimal", time_limit_s=3, out=out, target_gap=None, two_per_trip=True)
    assert any(a.get("from_ply") for a in doc["actions"])  # the warm start's greedy already pairs plies
    verify(load_plan(out), out)  # what plyteam simulate runs first: the schedule check accepts the trips
    # ... and so does simulate's own pre-check (the Blender layer animates two plies per trip:
    # tests/test_sim_trips.py)
    from argparse import ArgumentParser

    from plyteam.core.cli.commands.simulate import add_arguments, verify_plan

    parser = ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args([str(out), "--quick"])
    assert any(a.from_ply for a in verify_plan(args).actions)
    off = plan_plybook(book, approach="optimal", time_limit_s=3, out=out, two_per_trip=False)
    assert not any(a.get("from_ply") for a in off["actions"])
    assert off["planner"]["lower_bound_s"] > doc["planner"]["lower_bound_s"]


def _random_instance(rng) -> Instance:
    """One robot, 3-4 plies with single-gripper options on G1/G2, random axis positions and durations."""
    plies = tuple(f"P{k}" for k in range(rng.randint(3, 4)))
    options = []
    for p in plies:
        AXIS[p] = float(rng.randint(0, 3000))
        grippers = rng.choice((("R1.G1",), ("R1.G2",), ("R1.G1", "R1.G2")))
        transport, drape = AXIS[p] / 500 + rng.uniform(0, 2), rng.uniform(1, 5)
        ret = AXIS[p] / 500 + 1 + rng.uniform(0, 2)
        options.append(tuple(_opt(k, g, p, transport, drape, ret) for k, g in enumerate(grippers)))
    prec = tuple((a, b) for i, a in enumerate(plies) for b in plies[i + 1 :] if rng.random() < 0.3)
    return Instance(
        "random", ("R1",), plies, tuple(options), prec, table_axis_mm=(0.0,), rails=(RAIL,), two_per_trip=True
    )


def _enumerate(inst: Instance) -> float:
    """Optimum of a one-robot instance: the robot never waits, so a sequence of trips costs their sum."""
    m = trip_model(inst)
    n, best = len(inst.plies), float("inf")
    for order in itertools.permutations(inst.plies):
        pos = {p: i for i, p in enumerate(order)}  # the place order
        if any(pos[a] > pos[b] for a, b in inst.precedence):
            continue
        for choice in itertools.product(*(inst.options_of(p) for p in order)):
            for cut in itertools.product((False, True), repeat=n - 1):
                if any(cut[k] and cut[k + 1] for k in range(n - 2)):
                    continue  # at most two plies per trip
                total, k = 0.0, 0
                while k < n:
                    f, of = order[k], choice[k]
                    if k < n - 1 and cut[k]:
                        s, os_ = order[k + 1], choice[k + 1]
                        if not m.can_share(f, of, s, os_):
                            total = float("inf")
                            break
                        total += (
                            of.pick_s
                            + os_.pick_s
                            + of.place_s
                            + m.second_place_s(f, of, s, os_)
                            + os_.return_s[0]
                        )
                        k += 2
                    else:
                        total += of.cycle_s("R1")
                        k += 1
                best = min(best, total)
    return best


@pytest.mark.slow
def test_bounds_hold_and_the_model_finds_the_optimum_on_random_one_robot_instances():
    import random

    rng = random.Random(7)
    with_trips = 0
    for _ in range(12):
        inst = _random_instance(rng)
        best = _enumerate(inst)
        with_trips += best < _enumerate(replace(inst, two_per_trip=False)) - 1e-9
        assert lower_bound(inst) <= best + 1e-9
        s = cpsat.solve(inst, time_limit_s=5)
        assert check_schedule(inst, s) == []
        assert best - 1e-6 <= s.makespan_s <= best + 0.01 * 3 * len(inst.plies)  # 10 ms rounding per phase
        assert cpsat.lower_bound(inst, time_limit_s=1) <= best + 1e-9
    assert with_trips >= 6  # the trips matter in most of these instances


def test_the_trip_cover_is_exact_on_the_hand_made_case():
    # units: A 14, B 9, C 16, {A,C} 22, {A,B} 19 (B on G3), {B,C} 21: the best partition is {A,C} + B
    cover = trip_cover(instance())
    assert cover.bound_s == pytest.approx(31.0, abs=2e-3) and cover.bound_s <= 31.0
    assert cover.trips == (("A", "C"),) and cover.optimal
    assert trip_cover(instance(two_per_trip=False)) is None  # one ply per trip: the assignment DP is exact
    assert lower_bound(instance()) == pytest.approx(31.0, abs=2e-3)


def test_the_trip_cover_is_the_one_robot_optimum_and_never_above_it():
    """One robot never waits, so its optimum is the cheapest partition into units whenever the dependency
    order lets the units be sequenced (always without dependencies): the cover must equal the
    enumerated optimum there, and stay below it with dependencies."""
    import random

    rng = random.Random(11)
    tight = 0
    for k in range(14):
        inst = _random_instance(rng)
        if k % 2:
            inst = replace(inst, precedence=())
        best = _enumerate(inst)
        cover = trip_cover(inst)
        if cover is None:  # no pair may share a trip: one ply per trip, the DP bound applies
            assert lower_bound(inst) <= best + 1e-9
            continue
        assert cover.bound_s <= best + 1e-9
        assert lower_bound(inst) <= best + 1e-9
        if not inst.precedence:
            assert cover.bound_s == pytest.approx(best, abs=2e-3)
            tight += 1
    assert tight >= 5


def _opt2(index: int, robot: str, gripper: str, ply: str, transport: float, drape: float, ret: float):
    return replace(_opt(index, gripper, ply, transport, drape, ret), robots=(robot,), gripper_robots=(robot,))


def _two_robot_instance(rng) -> Instance:
    """Two robots (rails either side of the tool), 4-6 plies, single options on either robot's G1/G2,
    some team plies, random dependencies."""
    plies = tuple(f"P{k}" for k in range(rng.randint(4, 6)))
    options = []
    for p in plies:
        AXIS[p] = float(rng.randint(0, 3000))
        transport, drape = AXIS[p] / 500 + rng.uniform(0, 2), rng.uniform(1, 5)
        ret = AXIS[p] / 500 + 1 + rng.uniform(0, 2)
        if rng.random() < 0.2:
            team = replace(
                _opt(0, "R1.G1", p, transport, drape, ret),
                robots=("R1", "R2"),
                grippers=("R1.G1", "R2.G1"),
                gripper_robots=("R1", "R2"),
                kind="team",
                return_s=(ret, ret + 1),
                axis_mm=(AXIS[p], AXIS[p]),
            )
            options.append((team,))
            continue
        choices = rng.sample([("R1", "R1.G1"), ("R1", "R1.G2"), ("R2", "R2.G1"), ("R2", "R2.G2")], 2)
        options.append(tuple(_opt2(k, r, g, p, transport, drape, ret) for k, (r, g) in enumerate(choices)))
    prec = tuple((a, b) for i, a in enumerate(plies) for b in plies[i + 1 :] if rng.random() < 0.25)
    rail2 = replace(RAIL, origin_mm=(0.0, 1000.0, 0.0))
    return Instance(
        "random2",
        ("R1", "R2"),
        plies,
        tuple(options),
        prec,
        table_axis_mm=(0.0, 0.0),
        rails=(RAIL, rail2),
        two_per_trip=True,
    )


@pytest.mark.slow
def test_bounds_stay_below_every_valid_two_robot_schedule():
    """The extended bound (cover, assignment, load, table, chain) never exceeds a schedule the independent
    check accepts: CP-SAT's and list schedules under random priorities, with and without trips."""
    import random

    from plyteam.core.planning.bounds import compute_bounds

    rng = random.Random(5)
    covered = 0
    for _ in range(6):
        inst = _two_robot_instance(rng)
        lb = compute_bounds(inst)
        covered += lb.cover_s is not None
        data = cpsat.model_data(inst, spatial=False)
        schedules = [cpsat.solve(inst, time_limit_s=2)]
        for _ in range(5):
            prio = {p: rng.random() for p in inst.plies}
            for trips in (False, True):
                t = cpsat.list_schedule(data, prio, trips=trips)
                schedules.append(cpsat.to_schedule(inst, t, "list"))
        for s in schedules:
            assert check_schedule(inst, s) == []
            assert lb.best_s <= s.makespan_s + 1e-9
        assert cpsat.lower_bound(inst, time_limit_s=1) <= schedules[0].makespan_s + 1e-9
    assert covered >= 4


def test_the_cover_pairs_come_first_when_the_model_takes_only_some(monkeypatch):
    from plyteam.core.planning.cpsat import jobs

    monkeypatch.setattr(jobs, "MAX_TRIP_PAIRS", 1)
    data = cpsat.model_data(instance())
    assert [(t.a, t.b) for t in data.trips] == [("A", "C")] and not data.trips_complete
    assert cpsat.lower_bound(instance(), time_limit_s=1) == lower_bound(instance())  # no CP-SAT bound then
    s = cpsat.solve(instance(), time_limit_s=5)
    assert check_schedule(instance(), s) == [] and s.makespan_s == pytest.approx(31.0, abs=1e-6)
