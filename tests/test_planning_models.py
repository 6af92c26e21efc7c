"""Small real problems solved by ENHSP, with makespans checked by hand (and by an independent search)."""

from __future__ import annotations

import heapq
import json

import pytest
from instance_helpers import single, team
from plyteam.core.checks.conflicts import spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.instance import Instance, Option, Region
from plyteam.core.model.plan import validate
from plyteam.core.planning import solve
from plyteam.core.planning.run import plan_instance

pytestmark = pytest.mark.java


def either(pick: float, place: float, ret: float) -> tuple[Option, ...]:
    return (single(0, "R1", pick, place, ret), single(1, "R2", pick, place, ret))


def make(plies: dict[str, tuple[Option, ...]], precedence=()) -> Instance:
    return Instance("hand", ("R1", "R2"), tuple(plies), tuple(plies.values()), tuple(precedence))


def step_optimum(inst: Instance) -> float:
    """Dijkstra over the step semantics of the issue, written independently of the UP model.

    A step is one part (pick / place / return of a robot or team) or two parts of different robots
    (pick∥place, pick∥return, place∥return, return∥return) and lasts as long as its longer part.
    """
    robots = inst.robots

    def parts(state):
        where, placed, picked = state
        out = []
        for ply, opts in zip(inst.plies, inst.options, strict=True):
            for o in opts:
                idx = [robots.index(r) for r in o.robots]
                if ply not in picked and all(where[i] == ("free",) for i in idx):
                    out.append(("pick", ply, o, idx, o.pick_s))
                if (
                    all(where[i] == ("hold", ply, o.index) for i in idx)
                    and set(inst.predecessors(ply)) <= placed
                ):
                    out.append(("place", ply, o, idx, o.place_s))
                for k, i in enumerate(idx):
                    if where[i] == ("tool", ply, o.index):
                        out.append(("return", ply, o, [i], o.return_s[k]))
                if o.is_team and all(where[i] == ("tool", ply, o.index) for i in idx):
                    out.append(("return", ply, o, idx, max(o.return_s)))
        return out

    def apply(state, ps):
        where, placed, picked = list(state[0]), set(state[1]), set(state[2])
        for kind, ply, o, idx, _ in ps:
            for i in idx:
                where[i] = {
                    "pick": ("hold", ply, o.index),
                    "place": ("tool", ply, o.index),
                    "return": ("free",),
                }[kind]
            if kind == "pick":
                picked.add(ply)
            if kind == "place":
                placed.add(ply)
        return tuple(where), frozenset(placed), frozenset(picked)

    ok_pairs = {("pick", "place"), ("pick", "return"), ("place", "return"), ("return", "return")}
    start = (tuple(("free",) for _ in robots), frozenset(), frozenset())
    goal_placed = frozenset(inst.plies)
    best = {start: 0.0}
    heap = [(0.0, 0, start)]
    n = 0
    while heap:
        t, _, s = heapq.heappop(heap)
        if t > best.get(s, float("inf")):
            continue
        if s[1] == goal_placed and all(w == ("free",) for w in s[0]):
            return t
        ps = parts(s)
        steps = [[p] for p in ps]
        steps += [
            [a, b]
            for a in ps
            for b in ps
            if tuple(sorted((a[0], b[0]))) in ok_pairs
            and not set(a[3]) & set(b[3])
            and a[1] != b[1]
            or (a[0] == b[0] == "return" and a[3][0] < b[3][0] and len(a[3]) == len(b[3]) == 1)
        ]
        for st in steps:
            nxt = apply(s, st)
            nt = t + max(p[4] for p in st)
            if nt < best.get(nxt, float("inf")) - 1e-9:
                best[nxt] = nt
                n += 1
                heapq.heappush(heap, (nt, n, nxt))
    raise AssertionError("no plan")


@pytest.mark.slow
def test_two_plies_pipeline_hand_checked():
    # pick 2, place 5, return 3 on either robot. Traditional: 2 x (2+5+3) = 20. Step-model optimum:
    # R1 picks A (2) | R1 places A ∥ R2 picks B (5) | R1 returns ∥ R2 places B (5) | R2 returns (3) = 15.
    # Left-shifted, R2 places B as soon as its pick ends (4..9) and is back at 12 - also the true optimum,
    # since B cannot be picked before 2 and then needs 2+5+3.
    inst = make({"A": either(2, 5, 3), "B": either(2, 5, 3)})
    assert solve("traditional", inst).makespan_s == pytest.approx(20)
    par = solve("parallel", inst, engine="enhsp-opt", time_limit_s=60)
    assert par.planner["status"] == "optimal"
    assert par.planner["metric_total_time_s"] == pytest.approx(15)
    assert par.makespan_s == pytest.approx(12)
    assert check_schedule(inst, par) == []
    assert {a.robots for a in par.actions if a.kind == "pick"} == {("R1",), ("R2",)}  # both robots work
    simple = solve("simple", inst, engine="enhsp-opt", time_limit_s=60)
    assert simple.makespan_s == pytest.approx(20)  # no overlap in the simple model
    acts = sorted(simple.actions, key=lambda a: a.start_s)
    assert all(b.start_s >= a.end_s - 1e-9 for a, b in zip(acts, acts[1:], strict=False))


@pytest.mark.slow
def test_flexible_assignment_uses_the_non_default_option():
    # Option 0 (what the traditional plan takes) needs 2+10+3 = 15 s, option 1 only 2+4+3 = 9 s.
    inst = make({"A": (single(0, "R1", 2, 10, 3), single(1, "R2", 2, 4, 3))})
    assert solve("traditional", inst).makespan_s == pytest.approx(15)
    for approach in ("simple", "parallel"):
        s = solve(approach, inst, engine="enhsp-opt", time_limit_s=60)
        assert s.makespan_s == pytest.approx(9)
        assert s.chosen_options() == {"A": 1}


@pytest.mark.slow
def test_team_ply_hand_checked():
    # T needs both robots (pick 3, place 6, returns 4 / 5); S either robot (2, 5, 3).
    # simple (no overlap; the team drives back together, 5): 3+6+5 + 2+5+3 = 24.
    # parallel: team picks T (3), places (6), R1 returns (4), R1 picks S (2),
    # R1 places S ∥ R2 returns (5), R1 returns (3) = 23. R1 is the critical path: left-shifting keeps 23.
    inst = make({"T": (team(0, 3, 6, (4, 5)),), "S": either(2, 5, 3)})
    for approach, want in (("simple", 24), ("parallel", 23)):
        s = solve(approach, inst, engine="enhsp-opt", time_limit_s=60)
        assert s.planner["metric_total_time_s"] == pytest.approx(want), approach
        assert 23 - 1e-6 <= s.makespan_s <= want + 1e-6
        assert check_schedule(inst, s) == []
        picks = [a for a in s.actions if a.kind == "pick" and a.ply == "T"]
        assert picks[0].robots == ("R1", "R2")
    assert step_optimum(inst) == pytest.approx(23)


@pytest.mark.slow
@pytest.mark.parametrize("n", [3, 4])
def test_optimal_equals_independent_search(n):
    durations = [(2, 5, 3), (1.5, 6, 2.5), (3, 4, 3.5), (2.5, 5.5, 2)]
    plies = {
        f"P{i}": (
            single(0, "R1", *durations[i]),
            single(1, "R2", durations[i][0], durations[i][1] + 1, durations[i][2]),
        )
        for i in range(n)
    }
    inst = make(plies, precedence=[("P1", "P0")] + ([("P0", "P3")] if n == 4 else []))
    want = step_optimum(inst)
    got = solve("parallel", inst, engine="enhsp-opt", time_limit_s=120)
    assert got.planner["status"] == "optimal"
    assert got.planner["metric_total_time_s"] == pytest.approx(want, abs=2e-3)
    assert got.makespan_s <= want + 1e-6  # left-shifting never delays
    assert check_schedule(inst, got) == []


@pytest.mark.slow
def test_precedence_respected_against_plybook_order(tmp_path):
    # B is listed first but depends on A: every approach must place A first.
    inst = make({"B": either(2, 5, 3), "A": either(2, 5, 3), "C": either(2, 5, 3)}, precedence=[("A", "B")])
    for approach, engine in (
        ("traditional", None),
        ("simple", "enhsp"),
        ("parallel", "enhsp"),
        ("parallel", "enhsp-any"),
    ):
        out = tmp_path / f"{approach}_{engine}.json"
        doc = plan_instance(
            inst, approach=approach, engine=engine, time_limit_s=5 if engine == "enhsp-any" else 60, out=out
        )
        validate(json.loads(out.read_text()), str(out))  # what was written is a valid plyteam.plan/2
        places = {a["ply"]: a for a in doc["actions"] if a["kind"] == "place"}
        assert places["B"]["start_s"] >= places["A"]["end_s"] - 1e-6
        assert doc["precedence"] == [["A", "B"]]
        assert "plyteam-schedule-check" in doc["planner"]["validated_by"]
        if approach != "traditional":
            assert "up-sequential-plan-validator" in doc["planner"]["validated_by"]
        assert doc["baseline"]["makespan_s"] == pytest.approx(30)
        assert doc["planner"]["lower_bound_s"] <= doc["makespan_s"] + 1e-6


@pytest.mark.slow
def test_left_shift_keeps_region_and_precedence_rules():
    # as the two-ply case, but A and B overlap on the tool: B's drop waits for A's (7..12), R2 back at 15
    box = Region((0.0, 0.0, 0.0), (100.0, 100.0, 10.0))
    plies = {"A": either(2, 5, 3), "B": either(2, 5, 3)}
    inst = Instance("hand", ("R1", "R2"), tuple(plies), tuple(plies.values()), (), regions=(box, box))
    par = solve("parallel", inst, engine="enhsp-opt", time_limit_s=60)
    assert par.makespan_s == pytest.approx(15)
    assert spatial_violations(inst, par) == [] and check_schedule(inst, par) == []
    # with B depending on A instead, B's place waits for A to be down the same way
    dep = make(plies, precedence=[("A", "B")])
    par = solve("parallel", dep, engine="enhsp-opt", time_limit_s=60)
    assert par.makespan_s == pytest.approx(15) and check_schedule(dep, par) == []
