"""The optimal approach under the workspace model is as permissive as the workspace rule (issue 20, item
4): on small random cells it reaches the true optimum that the independent exhaustive search of
tests/test_workspace_bound.py finds, where a model without waiting at the tool stayed up to 17 % above
it (seed 1: 55.13 s against 47.23 s; seed 7: 53.38 s against 46.24 s). Every plan it writes passes the
independent checks (schedule, workspace, spatial)."""

from __future__ import annotations

import pytest
from plyteam.core.checks.conflicts import spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.checks.workspace import workspace_violations
from plyteam.core.model.kinds import ActionKind
from plyteam.core.planning.cpsat import solve
from plyteam.core.planning.cpsat.jobs import TICKS_PER_S
from test_workspace_bound import brute_force_optimum, random_cell


def _rounding_s(plies: int) -> float:
    """What the planners' 10 ms ticks may add on the critical path: each of a ply's pick, place and
    return is rounded up by less than one tick."""
    return 3 * plies / TICKS_PER_S


def _waits(schedule) -> int:
    """Returns that start after their place ended: a robot that waited at the tool."""
    places = {a.ply: a for a in schedule.actions if a.kind is ActionKind.PLACE}
    return sum(
        1 for a in schedule.actions if a.kind is ActionKind.RETURN and a.start_s > places[a.ply].end_s + 1e-6
    )


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 3, 7, 11])
def test_the_optimal_approach_reaches_the_brute_force_workspace_optimum(seed):
    inst = random_cell(seed, 4 if seed % 3 else 5)
    opt = brute_force_optimum(inst)
    tol = _rounding_s(len(inst.plies))
    # the exhaustive optimum is a true lower bound: the search stops once it is within the rounding (15-22 s
    # of wall for seeds 3 and 7 on a lightly loaded machine; the limit leaves room for a loaded CI run)
    got = solve(inst, time_limit_s=120, lower_bound_s=opt, target_gap=tol / opt)
    assert check_schedule(inst, got) == []
    assert workspace_violations(inst, got) == [] and spatial_violations(inst, got) == []
    assert got.makespan_s >= opt - 1e-6  # nothing beats the exhaustive optimum
    assert got.makespan_s <= opt + tol, (got.makespan_s, opt, got.planner.get("solver"))


@pytest.mark.slow
def test_waiting_at_the_tool_is_what_reaches_the_optimum_of_seed_1():
    """Seed 1's optimum needs a robot to wait at the tool while the other passes (without it the
    model's best was 55.13 s, the exhaustive search with every return pinned to its place's end
    55.10 s): the plan waits, and the checks accept the wait."""
    inst = random_cell(1, 4)
    opt = brute_force_optimum(inst)
    got = solve(inst, time_limit_s=120, lower_bound_s=opt, target_gap=_rounding_s(4) / opt)
    assert got.makespan_s <= opt + _rounding_s(4)
    assert _waits(got) >= 1
    assert check_schedule(inst, got) == [] and workspace_violations(inst, got) == []
