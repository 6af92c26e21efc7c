"""Lower bounds never exceed a feasible makespan; gaps are reported as makespan / bound - 1; time limits."""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plyteam.core.base.errors import PlanningError
from plyteam.core.checks.conflicts import spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.instance import Instance, Option
from plyteam.core.model.plan import plan_document, validate
from plyteam.core.model.schedule import Schedule, cycle_actions
from plyteam.core.planning import bounds, cpsat, solve
from plyteam.core.planning.random_instance import random_instance

ROBOTS = ("R1", "R2")
# strictly positive: the schedule check orders a lane by start time, so zero-length actions are ambiguous
durations = st.floats(min_value=0.1, max_value=30.0, allow_nan=False).map(lambda x: round(x, 3))


@st.composite
def instances(draw, max_plies: int = 7) -> Instance:
    """Arbitrary small two-robot instances: any mix of single/team options, any forward DAG."""
    n = draw(st.integers(1, max_plies))
    plies = tuple(f"p{i}" for i in range(n))
    options = []
    for _ in plies:
        k = draw(st.integers(1, 3))
        opts = []
        for idx in range(k):
            robots = draw(st.sampled_from([("R1",), ("R2",), ROBOTS]))
            opts.append(
                Option(
                    idx,
                    robots,
                    tuple(f"{r}.G1" for r in robots),
                    "team" if len(robots) > 1 else "single",
                    draw(durations),
                    draw(durations),
                    tuple(draw(durations) for _ in robots),
                )
            )
        options.append(tuple(opts))
    edges = draw(
        st.sets(
            st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).filter(lambda e: e[0] < e[1]),
            max_size=2 * n,
        )
    )
    return Instance(
        "hyp", ROBOTS, plies, tuple(options), tuple((plies[a], plies[b]) for a, b in sorted(edges))
    )


def sequential(inst: Instance, rng: random.Random) -> Schedule:
    """A valid schedule built independently of the planner: one ply at a time, random option."""
    actions, t = [], 0.0
    for ply in inst.layup_order():
        opt = rng.choice(inst.options_of(ply))
        pick, place, rets = cycle_actions(inst, ply, opt.index, t)
        actions += [pick, place, *rets]
        t = max(r.end_s for r in rets)
    return Schedule("sequential", tuple(actions))


def random_list(inst: Instance, rng: random.Random) -> Schedule:
    """A valid parallel schedule: the greedy with random priorities and random fixed options."""
    data = cpsat.model_data(inst, spatial=False)
    prio = {p: rng.random() for p in inst.plies}
    opts = {p: rng.choice(inst.options_of(p)).index for p in inst.plies}
    return cpsat.to_schedule(inst, cpsat.list_schedule(data, prio, opts), "list")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(inst=instances(), seed=st.integers(0, 10**6))
def test_lower_bound_never_exceeds_a_feasible_makespan(inst, seed):
    rng = random.Random(seed)
    lb = bounds.compute_bounds(inst)
    for schedule in (sequential(inst, rng), random_list(inst, rng), random_list(inst, rng)):
        assert check_schedule(inst, schedule) == []
        assert lb.best_s <= schedule.makespan_s + 1e-9, (lb, schedule.makespan_s)


@pytest.mark.slow
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(inst=instances(max_plies=5), seed=st.integers(0, 10**6))
def test_cpsat_bound_and_schedule_are_consistent(inst, seed):
    """The certified CP-SAT bound is below every feasible makespan, and its own schedule is valid."""
    s = cpsat.solve(inst, time_limit_s=5)
    assert check_schedule(inst, s) == []
    relaxed = cpsat.lower_bound(inst, time_limit_s=2)
    for other in (sequential(inst, random.Random(seed)), random_list(inst, random.Random(seed)), s):
        assert relaxed <= other.makespan_s + 1e-9
        assert s.planner["lower_bound_s"] <= other.makespan_s + 1e-9


def test_bounds_on_random_cell_like_instances():
    for seed in range(20):
        inst = random_instance(12, seed)
        rng = random.Random(seed)
        b = bounds.lower_bound(inst)
        for _ in range(5):
            assert b <= random_list(inst, rng).makespan_s + 1e-9
        assert b <= sequential(inst, rng).makespan_s + 1e-9


def test_each_relaxation_is_tight_where_it_should_be():
    one = lambda i, r, p, pl, ret: Option(i, (r,), (f"{r}.G1",), "single", p, pl, (ret,))  # noqa: E731
    # table-bound: long picks, short rest -> the table is the bottleneck: 3 x 10 + 1 + 1
    inst = Instance(
        "table",
        ROBOTS,
        ("a", "b", "c"),
        tuple((one(0, "R1", 10, 1, 1), one(1, "R2", 10, 1, 1)) for _ in range(3)),
        (),
    )
    assert bounds.table_bound(inst) == pytest.approx(32.0)
    # load-bound: only R1 can do anything: the sum of its cycles
    inst = Instance("load", ROBOTS, ("a", "b"), ((one(0, "R1", 1, 5, 2),), (one(0, "R1", 1, 5, 2),)), ())
    assert bounds.load_bound(inst) == pytest.approx(16.0)
    # precedence chain a -> b -> c: pick 1 + places 5 + 6 + 7 + return 2
    inst = Instance(
        "chain",
        ROBOTS,
        ("a", "b", "c"),
        ((one(0, "R1", 1, 5, 2),), (one(0, "R2", 1, 6, 2),), (one(0, "R1", 1, 7, 2),)),
        (("a", "b"), ("b", "c")),
    )
    assert bounds.precedence_bound(inst) == pytest.approx(21.0)
    assert cpsat.solve(inst, time_limit_s=5).makespan_s == pytest.approx(21.0)


def test_cycle_in_dependencies_is_a_clear_error():
    one = Option(0, ("R1",), ("R1.G1",), "single", 1, 1, (1,))
    inst = Instance("cyc", ROBOTS, ("a", "b"), ((one,), (one,)), (("a", "b"), ("b", "a")))
    with pytest.raises(PlanningError, match="cycle"):
        bounds.lower_bound(inst)


@pytest.mark.slow
def test_gap_is_reported_correctly_and_plan_is_valid(tmp_path):
    inst = random_instance(10, 3, safety_distance_mm=100.0)
    s = solve("optimal", inst, time_limit_s=10)
    p = s.planner
    assert p["engine"] == "cp-sat"
    assert p["lower_bound_s"] >= bounds.lower_bound(inst) - 1e-6
    # the plan's bound is the approach-independent one; CP-SAT's bound of its own (spatial) model is kept apart
    assert p["lower_bound_s"] == pytest.approx(p["bounds"]["best_s"], abs=1e-6)
    assert p["bounds"]["cpsat_model_s"] is not None
    assert p["gap"] == pytest.approx(s.makespan_s / p["lower_bound_s"] - 1, abs=1e-6)
    assert s.makespan_s >= p["bounds"]["cpsat_model_s"] - 1e-6
    if p["status"] == "optimal":  # only the 10 ms rounding separates makespan and the model's bound
        slack = cpsat.rounding_slack_s(cpsat.model_data(inst))
        assert s.makespan_s - p["bounds"]["cpsat_model_s"] <= 2 * slack + 1e-6
    assert bounds.gap(110.0, 100.0) == pytest.approx(0.1)
    assert bounds.gap(100.0, 0.0) is None
    doc = plan_document(inst, s, plan_path=tmp_path / "plan.json")
    validate(doc)
    assert doc["planner"]["gap"] == p["gap"]


@pytest.mark.parametrize("limit", [1.0, 0.0])
def test_short_time_limit_still_gives_a_valid_schedule(limit):
    inst = random_instance(40, 7, safety_distance_mm=300.0)
    s = solve("optimal", inst, time_limit_s=limit)
    assert check_schedule(inst, s) == []
    assert spatial_violations(inst, s) == []
    assert s.planner["status"] in (
        {"optimal", "feasible", "fallback-list-schedule"} if limit else {"fallback-list-schedule"}
    )
    assert s.planner["gap"] == pytest.approx(s.makespan_s / s.planner["lower_bound_s"] - 1, abs=1e-6)
    assert s.planner["time_limit_s"] == limit


def test_seed_schedule_is_used_and_never_worsened():
    inst = random_instance(15, 11, safety_distance_mm=200.0)
    seed = sequential(inst, random.Random(0))
    s = solve("optimal", inst, time_limit_s=2, seed=seed)
    assert s.planner["seed"]["makespan_s"] == pytest.approx(seed.makespan_s)
    assert s.makespan_s <= seed.makespan_s + 1e-6
    assert check_schedule(inst, s) == []
