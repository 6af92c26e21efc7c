"""``--verify``: the closed loop of the planner with the simulation's motion check (bpy in a child).

The case: two plies of the sample, P09 by R1 and P04 by R2 (their only options kept). Their optimal
plan (35.5 s) makes R1's grippers touch R2's at the shared table at 6.53-6.61 s (the planner's own
spatial rules do not see it). That contact lasts 80 ms, less than the sampled Blender check's 0.21 s
step: since the rig's keys are linear (core/motion/rig.py) the sampled check passes over it, and the
continuous check (core.checks.clearance, ``--motion-check continuous``) finds it, so the loop runs that
check here. The loop must add the colliding phase pair, re-plan, and end with a plan whose motion is
clean; the Blender check of the final plan is clean too.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from plyteam.core.model.plan import load_plan
from plyteam.core.planning.run import load_instance, plan_instance
from plyteam.core.planning.verify import clearance_check, motion_child, outcome_line

pytestmark = pytest.mark.bpy
pytest.importorskip("bpy")

SAMPLE = Path(__file__).resolve().parent.parent / "samples" / "semicylinder" / "plybook.json"


def two_plies():
    inst, book, cell = load_instance(SAMPLE)
    robots = {"P09": "R1", "P04": "R2"}
    keep = tuple(robots)
    sub = replace(
        inst,
        name="P09+P04",
        plies=keep,
        options=tuple(tuple(o for o in inst.options_of(p) if o.robots == (robots[p],)) for p in keep),
        precedence=tuple((a, b) for a, b in inst.precedence if a in keep and b in keep),
        regions=tuple(inst.region_of(p) for p in keep) if inst.regions else (),
    )
    return sub, book, cell


def test_verify_converges_from_a_plan_whose_robots_meet(tmp_path):
    inst, book, cell = two_plies()
    out = tmp_path / "plan.json"
    run = dict(approach="optimal", time_limit_s=10, plybook_path=book, cell_path=cell, out=out, verify=True)
    run["verify_check"] = clearance_check
    # no re-plan allowed: the plan's motion collides and the plan says so
    capped = plan_instance(inst, verify_iterations=0, **run)
    v = capped["planner"]["verify"]
    assert v["outcome"] == "iteration-cap" and v["collisions"] >= 1
    first = v["iterations"][0]["collisions"][0]
    assert first["between"] == ["R1", "R2"] and first["pairs"]
    assert "remain after 0 re-plan(s)" in outcome_line(capped)
    # the loop: the colliding pairs kept apart, re-planned until the motion check is clean
    doc = plan_instance(inst, **run)
    v = doc["planner"]["verify"]
    assert v["outcome"] == "clean" and v["collisions"] == 0 and outcome_line(doc) is None
    assert len(v["iterations"]) >= 2 and v["iterations"][0]["collisions"]
    assert not v["iterations"][-1]["collisions"]
    assert v["phase_conflicts"] and doc["checks"]["spatial_conflicts"]["ok"]
    assert doc["makespan_s"] >= doc["planner"]["lower_bound_s"] - 1e-6
    # what was written is a valid plan, and its motion, checked again on its own, is clean
    written = load_plan(out)
    assert written["planner"]["verify"]["outcome"] == "clean"
    assert clearance_check(written, out)["collisions"] == [] == motion_child(written, out)["collisions"]


def test_the_last_re_plan_also_keeps_the_arms_envelopes_apart(tmp_path):
    # one re-plan allowed: it is the last, so it takes the workspace rule as well as the learnt pairs
    inst, book, cell = two_plies()
    out = tmp_path / "plan.json"
    doc = plan_instance(
        inst,
        approach="optimal",
        time_limit_s=10,
        plybook_path=book,
        cell_path=cell,
        out=out,
        verify=True,
        verify_iterations=1,
        verify_check=clearance_check,
    )
    v = doc["planner"]["verify"]
    assert v["workspace_rule_from_plan"] == 1 and len(v["iterations"]) == 2
    assert v["iterations"][0]["collisions"]  # the first plan's motion collided
    assert v["outcome"] == "clean" and not v["iterations"][-1]["collisions"]
    spatial = doc["checks"]["spatial_conflicts"]
    assert spatial["ok"] and spatial["workspace_model"] is True  # checked, not only advised
    written = load_plan(out)
    assert clearance_check(written, out)["collisions"] == [] == motion_child(written, out)["collisions"]
