"""approach optimal on small instances whose optimum is known by hand and by exhaustive enumeration."""

from __future__ import annotations

import itertools

import pytest
from instance_helpers import R, box, single, team
from plyteam.core.checks.conflicts import spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.instance import Instance
from plyteam.core.planning import cpsat, solve
from plyteam.core.planning.bounds import lower_bound


def enumerate_optimum(inst: Instance) -> float:
    """Exact optimum by brute force: every pick order x option choice x order of conflicting places.

    For a fixed orientation of all resources, the earliest-start times (longest paths) give the best
    schedule with that orientation, so the minimum over orientations is the optimum.
    """
    from plyteam.core.checks.conflicts import region_conflicts

    plies = inst.plies
    pairs = region_conflicts(inst)
    best = float("inf")
    for order in itertools.permutations(plies):
        for choice in itertools.product(*(inst.options_of(p) for p in plies)):
            opt = dict(zip(plies, choice, strict=True))
            for flips in itertools.product((False, True), repeat=len(pairs)):
                best = min(best, _earliest(inst, order, opt, dict(zip(pairs, flips, strict=True))))
    return best


def _earliest(inst, order, opt, flips) -> float:
    pick = dict.fromkeys(inst.plies, 0.0)
    place = dict.fromkeys(inst.plies, 0.0)
    for _ in range(4 * len(inst.plies) + 4):  # fixed point of t_j >= t_i + d; no change => earliest times
        changed = False

        def lift(d, key, value):
            nonlocal changed
            if value > d[key] + 1e-9:
                d[key], changed = value, True

        for prev, nxt in itertools.pairwise(order):
            lift(pick, nxt, pick[prev] + opt[prev].pick_s)
        for k, nxt in enumerate(order):
            o = opt[nxt]
            lift(place, nxt, pick[nxt] + o.pick_s)
            for r in o.robots:
                earlier = [p for p in order[:k] if r in opt[p].robots]
                if earlier:
                    p = earlier[-1]
                    lift(pick, nxt, place[p] + opt[p].place_s + opt[p].return_of(r))
        for b, a in inst.precedence:
            lift(place, a, place[b] + opt[b].place_s)
        for (a, b), flip in flips.items():
            first, second = (b, a) if flip else (a, b)
            if not set(opt[a].robots) & set(opt[b].robots):
                lift(place, second, place[first] + opt[first].place_s)
        if not changed:
            return max(place[p] + opt[p].place_s + max(opt[p].return_s) for p in inst.plies)
    return float("inf")  # a cyclic orientation (e.g. against the precedence): not a schedule


def _check(inst, schedule):
    assert check_schedule(inst, schedule) == []
    assert spatial_violations(inst, schedule) == []
    assert schedule.planner["status"] == "optimal"
    assert schedule.planner["lower_bound_s"] <= schedule.makespan_s + 1e-9
    assert lower_bound(inst) <= schedule.makespan_s + 1e-9


def test_two_singles_in_parallel_by_hand():
    # Each robot takes one ply: picks back to back on the table (2 s each), then place 10 s, return 4 s.
    # Best: a picked at 0 by either robot, b at 2 by the other; ends at 2 + 2 + 10 + 4 = 18 s.
    a = (single(0, "R1", 2, 10, 4, axis=0.0), single(1, "R2", 2, 10, 4, axis=0.0))
    inst = Instance("hand-2", R, ("a", "b"), (a, a), ())
    s = solve("optimal", inst, time_limit_s=10)
    _check(inst, s)
    assert s.makespan_s == pytest.approx(18.0)
    assert enumerate_optimum(inst) == pytest.approx(18.0)
    assert {s.chosen_options()["a"], s.chosen_options()["b"]} == {0, 1}


def test_only_optimum_uses_non_default_option():
    # Ply a: option 0 = R1 alone (place 20 s), option 1 = team (place 6 s). Ply b: R1 only, place 5 s.
    # Traditional (first option, in order) a/0 then b: 1+20+2 + 1+5+2 = 31 s. With the team option:
    # a team 0..1 pick, 1..7 place, returns end 9; b R1 picks at 9: 9+1+5+2 = 17 s. a/0 in parallel
    # with b is impossible (b needs R1 as well): a/0 first or second costs >= 30 s.
    a = (single(0, "R1", 1, 20, 2, axis=0.0), team(1, 1, 6, (2, 2), axes=(0.0, 0.0)))
    b = (single(0, "R1", 1, 5, 2, axis=0.0),)
    inst = Instance("hand-option", R, ("a", "b"), (a, b), ())
    s = solve("optimal", inst, time_limit_s=10)
    _check(inst, s)
    assert s.makespan_s == pytest.approx(17.0)
    assert s.chosen_options() == {"a": 1, "b": 0}
    assert enumerate_optimum(inst) == pytest.approx(17.0)


def test_precedence_is_respected_and_optimal():
    # b lies over a: b may only be placed once a is down. Three plies, either robot.
    opts = lambda place: (single(0, "R1", 2, place, 3, axis=0.0), single(1, "R2", 2, place, 3, axis=0.0))  # noqa: E731
    inst = Instance("hand-prec", R, ("a", "b", "c"), (opts(10), opts(6), opts(8)), (("a", "b"),))
    s = solve("optimal", inst, time_limit_s=10)
    _check(inst, s)
    places = {x.ply: x for x in s.actions if x.kind == "place"}
    assert places["b"].start_s >= places["a"].end_s - 1e-9
    assert s.makespan_s == pytest.approx(enumerate_optimum(inst))


def test_spatial_conflict_forces_another_order():
    # R1 can only do a (long place, long return). R2 does b and c. a and b are dropped in the same
    # tool region. Without the conflict R2 does b and c in any order while R1 handles a: 29 s.
    # With it the only optimum picks a, c, b: c is dropped beside a, b waits until a is down (30 s);
    # b first would hold a back (36 s), c before a costs 31 s.
    a = (single(0, "R1", 1, 20, 8, axis=0.0),)
    b = (single(0, "R2", 1, 7, 2, axis=0.0),)
    c = (single(0, "R2", 1, 5, 2, axis=0.0),)
    free = Instance(
        "hand-free",
        R,
        ("a", "b", "c"),
        (a, b, c),
        (),
        regions=(box(0, 500), box(400, 900), box(3000, 3500)),
        safety_distance_mm=0.0,
    )
    tight = Instance(
        "hand-tight",
        R,
        ("a", "b", "c"),
        (a, b, c),
        (),
        regions=(box(0, 500), box(700, 1200), box(3000, 3500)),
        safety_distance_mm=300.0,
    )
    s_free = solve("optimal", Instance("nofree", R, ("a", "b", "c"), (a, b, c), ()), time_limit_s=10)
    s_tight = solve("optimal", tight, time_limit_s=10)
    s_overlap = solve("optimal", free, time_limit_s=10)
    for inst, s in ((tight, s_tight), (free, s_overlap)):
        _check(inst, s)
        assert s.makespan_s == pytest.approx(enumerate_optimum(inst))
        places = {x.ply: x for x in s.actions if x.kind == "place"}
        assert places["b"].start_s >= places["a"].end_s - 1e-9  # b dropped only after a
        assert places["c"].start_s < places["a"].end_s  # c went first, beside a
    picks = sorted((x for x in s_free.actions if x.kind == "pick"), key=lambda x: x.start_s)
    free_order = [x.ply for x in picks]
    tight_order = [
        x.ply for x in sorted((x for x in s_tight.actions if x.kind == "pick"), key=lambda x: x.start_s)
    ]
    assert free_order != tight_order or s_free.makespan_s < s_tight.makespan_s
    assert s_free.makespan_s == pytest.approx(29.0)  # a: pick 0..1, place 1..21, return 21..29
    assert s_tight.makespan_s == pytest.approx(30.0)  # c 1..2..7..9; b 9..10, held, placed 21..28, back 30
    assert tight_order == ["a", "c", "b"]


def test_random_small_instances_match_enumeration():
    from plyteam.core.planning.random_instance import random_instance

    for seed in range(3):
        inst = random_instance(3, seed, safety_distance_mm=200.0)
        s = solve("optimal", inst, time_limit_s=10)
        _check(inst, s)
        best = enumerate_optimum(inst)
        # the model runs on 10 ms ticks with durations rounded up: optimal up to that rounding
        slack = cpsat.rounding_slack_s(cpsat.model_data(inst))
        assert best - 1e-6 <= s.makespan_s <= best + slack + 1e-6
        assert s.planner["lower_bound_s"] <= best + 1e-6
