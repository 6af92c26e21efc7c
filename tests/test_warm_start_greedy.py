"""The warm start's iterated greedy (core.planning.cpsat.warm_start) under the workspace model: a try
budget (not wall time) makes it reproducible, its schedules pass the independent checks, and on small
random cells it comes within 0.7 % of the exhaustive optimum of tests/test_workspace_bound.py where the
priority rules alone are 1.5-6 % above it (seed 3: 59.43 -> 56.53 s, optimum 56.15 s; seed 11: 46.62 ->
45.99 s, optimum 45.95 s). Not on seeds 1 and 7 (55.14 / 53.39 s against 47.23 / 46.24 s): their optima
need a robot to wait at the tool for a ply placed *after* its own, which a decoder placing one ply at a
time never does; CP-SAT finds those (tests/test_optimal_workspace.py)."""

from __future__ import annotations

import pytest
from plyteam.core.checks.conflicts import spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.checks.workspace import workspace_violations
from plyteam.core.planning.cpsat.jobs import TICKS_PER_S, makespan, model_data, to_schedule
from plyteam.core.planning.cpsat.warm_start import best_list_schedule, greedy_budget
from test_workspace_bound import brute_force_optimum, random_cell


def test_the_budget_is_a_try_count_with_a_cpu_cap():
    assert greedy_budget(60) == (1500, 15.0)
    assert greedy_budget(0) == (0, 0.0)
    assert greedy_budget(3600)[0] == 5000


@pytest.mark.parametrize("seed", [3, 11])
def test_the_iterated_greedy_is_reproducible_valid_and_near_the_exhaustive_optimum(seed):
    inst = random_cell(seed, 4 if seed % 3 else 5)
    opt = brute_force_optimum(inst)
    data = model_data(inst)
    rules, _ = best_list_schedule(data)
    tries, _ = greedy_budget(60)
    got, label = best_list_schedule(data, tries=tries)
    again, _ = best_list_schedule(data, tries=tries)
    assert got == again  # the same tries give the same schedule, however busy the machine
    assert f"improved in {tries} tries" in label
    schedule = to_schedule(inst, got, "warm start")
    assert check_schedule(inst, schedule) == []
    assert workspace_violations(inst, schedule) == [] and spatial_violations(inst, schedule) == []
    assert schedule.makespan_s >= opt - 1e-6  # nothing beats the exhaustive optimum
    assert makespan(got) < makespan(rules)
    assert makespan(got) / TICKS_PER_S <= 1.007 * opt, (makespan(got), makespan(rules), opt)
