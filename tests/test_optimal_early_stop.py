"""Early stop of the optimal approach and the one lower bound every approach is measured against."""

from __future__ import annotations

import pytest
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.planning import solve
from plyteam.core.planning.bounds import lower_bound
from plyteam.core.planning.random_instance import random_instance
from plyteam.core.planning.run import plan_instance


def test_a_reached_target_gap_ends_the_search_before_cp_sat():
    inst = random_instance(14, 5)
    s = solve("optimal", inst, time_limit_s=30, target_gap=1.0)  # any list schedule is within 100 %
    p = s.planner
    assert check_schedule(inst, s) == []
    assert p["status"] in ("target-gap", "optimal") and p["gap"] <= 1.0
    assert "solver" not in p  # no CP-SAT phase ran: the warm start already met the target


def test_without_a_target_the_search_runs_its_phases():
    inst = random_instance(14, 5)
    # 6 s: the phases get what the model, warm start and bounds leave of the wall-clock limit, which on a
    # loaded machine was all of 2 s (no phase ran)
    p = solve("optimal", inst, time_limit_s=6, target_gap=None).planner
    assert p["solver"] and not any(ph["stopped_at_target_gap"] for ph in p["solver"])
    assert p["target_gap"] is None


def test_every_approach_reports_the_shared_bound():
    inst = random_instance(8, 7, safety_distance_mm=100.0)
    shared = 0.9 * lower_bound(inst)  # still a bound, and distinguishable from what each run would compute
    docs = [
        plan_instance(inst, approach=a, time_limit_s=5, lower_bound_s=shared)
        for a in ("traditional", "optimal")
    ]
    assert [d["planner"]["lower_bound_s"] for d in docs] == [pytest.approx(shared, abs=1e-6)] * 2
    for d in docs:
        assert d["planner"]["gap"] == pytest.approx(d["makespan_s"] / shared - 1, abs=1e-5)
