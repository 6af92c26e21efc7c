"""The parallel approach at scale: windows of plies along the lay-up order, planned in turn."""

from __future__ import annotations

import pytest
from plyteam.core.checks.conflicts import spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.planning import solve
from plyteam.core.planning.enhsp_models import windows
from plyteam.core.planning.random_instance import random_instance


def test_windows_cover_the_plies_in_a_topological_order():
    inst = random_instance(11, 3)
    parts = windows(inst, 4)
    assert [len(w.plies) for w in parts] == [4, 4, 3]
    assert [p for w in parts for p in w.plies] == inst.layup_order()
    seen: set[str] = set()
    for w in parts:  # every predecessor lies in the same or an earlier window
        assert all(b in seen or b in w.plies for p in w.plies for b in inst.predecessors(p))
        assert all(a in w.plies and b in w.plies for a, b in w.precedence)
        seen |= set(w.plies)


@pytest.mark.slow
@pytest.mark.java
def test_windowed_parallel_plan_is_valid_and_beats_the_baseline():
    inst = random_instance(10, 4, safety_distance_mm=100.0)
    s = solve("parallel", inst, time_limit_s=40, window_plies=4)
    p = s.planner
    assert [w["plies"] for w in p["windows"]] == [4, 4, 2]
    assert check_schedule(inst, s) == [] and spatial_violations(inst, s) == []
    assert s.makespan_s < solve("traditional", inst).makespan_s
    # the step schedules laid end to end are a valid plan; the left shift never lengthens it
    assert s.makespan_s <= p["metric_total_time_s"] + 1e-6
