"""LPG-td (up-lpg) as a second numeric PDDL engine on the ENHSP models.

The engine only exists where up-lpg installs (Linux x86-64, Python <= 3.12: the LTS lane); the tests
marked ``lpg`` run there (`make test-lts`), the others in every lane.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from instance_helpers import single
from plyteam.core.base.errors import PlanningError
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.instance import Instance
from plyteam.core.planning import enhsp_models, lpg_runner, solve
from plyteam.core.planning.run import load_instance, plan_instance

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "semicylinder" / "plybook.json"


def two_plies() -> Instance:
    # pick 2, place 5, return 3 on either robot; traditional 20 s, parallel step optimum 15 s, shifted 12 s
    either = (single(0, "R1", 2, 5, 3), single(1, "R2", 2, 5, 3))
    return Instance("hand", ("R1", "R2"), ("A", "B"), (either, either), ())


def test_plan_file_maps_back_to_the_models_actions():
    from unified_planning.io import PDDLWriter

    model = enhsp_models.build_model(two_plies(), "parallel")
    writer = PDDLWriter(model.problem)
    writer.get_domain()
    pick = next(a for a in model.problem.actions if a.name == "pick_A_o0_R1")
    name = writer.get_pddl_name(pick)  # the writer's PDDL names are lower case; LPG may print upper case
    sol = f"; Version LPG-td-1.4\n\n 0.0000: ({name.upper()}) [D:1.00; C:2.00]\n"
    plan = lpg_runner.parse_plan(sol, model.problem, writer.get_item_named)
    assert [a.action for a in plan.actions] == [pick]
    with pytest.raises(PlanningError, match="does not have"):
        lpg_runner.parse_plan(" 0.0000: (no_such_step) [D:1.00]\n", model.problem, writer.get_item_named)
    with pytest.raises(PlanningError, match="cannot read"):
        lpg_runner.parse_plan("garbage\n", model.problem, writer.get_item_named)


def test_missing_package_is_one_clear_error(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda n, *a: None if n == "up_lpg" else real(n, *a))
    with pytest.raises(PlanningError, match="up-lpg package.*Python 3.11 lane"):
        lpg_runner.binary()
    with pytest.raises(PlanningError, match="up-lpg"):
        solve("parallel", two_plies(), engine="lpg", time_limit_s=5)


@pytest.mark.slow
@pytest.mark.skipif(lpg_runner.available(), reason="up-lpg is installed in this lane")
def test_cli_without_up_lpg_exits_2_with_one_line(tmp_path):
    out = tmp_path / "plan.json"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "plan",
            "--no-verify",
            "--no-workspace-model",
            str(SAMPLE),
            "--engine",
            "lpg",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert "up-lpg" in r.stderr and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0
    assert not out.exists()


@pytest.mark.lpg
def test_lpg_plans_the_hand_case_within_the_step_model():
    inst = two_plies()
    par = solve("parallel", inst, engine="lpg", time_limit_s=10)
    assert par.planner["engine"] == "lpg"
    assert check_schedule(inst, par) == []
    # a valid step plan lies between the step optimum (15 s) and the sequential 20 s; left-shifted it
    # can only get shorter, never below the true optimum of 12 s
    assert 15 - 1e-6 <= par.planner["metric_total_time_s"] <= 20 + 1e-6
    assert 12 - 1e-6 <= par.makespan_s <= par.planner["metric_total_time_s"] + 1e-6
    simple = solve("simple", inst, engine="lpg", time_limit_s=10)
    assert simple.makespan_s == pytest.approx(20)  # one action at a time by definition


@pytest.mark.lpg
def test_lpg_on_the_sample_is_validated_and_beats_traditional():
    inst, _, _ = load_instance(SAMPLE)
    doc = plan_instance(inst, approach="parallel", engine="lpg", time_limit_s=15)
    planner = doc["planner"]
    assert planner["engine"] == "lpg" and planner["plans_found"] >= 1
    assert "up-sequential-plan-validator" in planner["validated_by"]
    assert doc["makespan_s"] < 0.9 * doc["baseline"]["makespan_s"]
