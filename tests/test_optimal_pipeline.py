"""approach optimal end to end: seeded by a real ENHSP plan, and through the plan pipeline on the sample."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from plyteam.core.checks.conflicts import spatial_violations
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.plan import load_plan
from plyteam.core.planning import solve
from plyteam.core.planning.random_instance import random_instance

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "semicylinder" / "plybook.json"


@pytest.mark.slow
@pytest.mark.java
@pytest.mark.skipif(shutil.which("java") is None, reason="needs a Java runtime for ENHSP")
def test_enhsp_plan_seeds_the_optimal_search():
    inst = random_instance(6, 4)
    enhsp = solve("parallel", inst, engine="enhsp", time_limit_s=60)
    assert check_schedule(inst, enhsp) == []
    best = solve("optimal", inst, time_limit_s=5, seed=enhsp)
    assert best.planner["seed"] == {"approach": enhsp.approach, "makespan_s": pytest.approx(enhsp.makespan_s)}
    assert check_schedule(inst, best) == [] and spatial_violations(inst, best) == []
    assert best.makespan_s <= enhsp.makespan_s + 1e-6
    assert best.planner["lower_bound_s"] <= best.makespan_s + 1e-9


@pytest.mark.slow
def test_sample_plan_through_the_pipeline(tmp_path):
    from plyteam.core.planning.run import plan_plybook

    out = tmp_path / "plan.json"
    # a 5 % target gap: the sample's best list schedule already reaches it (487.84 s against the cheap
    # bound 466.15 s, 4.7 %), so the search ends there whatever the machine's speed. With the default 2 %
    # the answer depends on how far CP-SAT gets in the time limit (3.5 % "feasible" in 3 s on a loaded
    # machine), which no test can pin down.
    doc = plan_plybook(SAMPLE, approach="optimal", time_limit_s=3, out=out, target_gap=0.05)
    again = load_plan(out)  # schema-valid on disk
    assert again["makespan_s"] == doc["makespan_s"]
    assert doc["approach"] == "optimal" and doc["planner"]["engine"] == "cp-sat"
    assert doc["baseline"]["ratio"] < 0.75  # far shorter than one robot after the other
    assert doc["checks"]["spatial_conflicts"]["ok"] is True
    pl = doc["planner"]
    assert 0 <= pl["gap"] == pytest.approx(doc["makespan_s"] / pl["lower_bound_s"] - 1, abs=1e-5)
    assert pl["gap"] < 0.1
    assert json.loads(out.read_text())["planner"]["status"] == "target-gap"
    # the target gap ends the search as soon as it is reached, never later: here before any CP-SAT phase
    # and before the warm start's random swaps
    assert pl["gap"] <= pl["target_gap"] == 0.05
    assert "solver" not in pl and "improved" not in pl["warm_start"]
