"""The 23-ply sample end to end: the parallel plan is valid and clearly shorter than the traditional one,
and the commands write schema-valid plans, PDDL and Gantt charts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from plyteam.core.model.plan import load_plan
from plyteam.core.planning.run import load_instance, plan_instance

pytestmark = pytest.mark.java
REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "semicylinder" / "plybook.json"


@pytest.fixture(scope="module")
def instance():
    return load_instance(SAMPLE)[0]


@pytest.mark.slow
def test_sample_parallel_plan_valid_and_shorter(instance, tmp_path):
    out = tmp_path / "plan.json"
    doc = plan_instance(
        instance,
        approach="parallel",
        engine="enhsp",
        time_limit_s=60,
        out=out,
        plybook_path=SAMPLE,
        cell_path=SAMPLE.parent / "cell.json",
    )
    loaded = load_plan(out)  # schema-valid on disk
    assert loaded == doc
    assert doc["planner"]["status"] == "satisficing"
    assert doc["approach"] == "parallel"
    assert doc["baseline"]["ratio"] <= 0.85
    assert set(doc["plies"]) == set(instance.plies) and len(doc["plies"]) == 23
    assert doc["planner"]["lower_bound_s"] <= doc["makespan_s"]
    # the parallel model keeps conflicting drops apart: the independent spatial check finds nothing
    spatial = doc["checks"]["spatial_conflicts"]
    assert spatial["ok"] is True and spatial["violations"] == [] and spatial["conflicting_ply_pairs"] > 0
    # both robots pick, and some of their actions overlap in time (that is the point of `parallel`)
    lanes = {
        r: [a for a in doc["actions"] if r in a["robots"] and len(a["robots"]) == 1] for r in doc["robots"]
    }
    assert all(lanes.values())
    assert any(
        a["start_s"] < b["end_s"] and b["start_s"] < a["end_s"] for a in lanes["R1"] for b in lanes["R2"]
    )
    # the plan's place actions carry drop poses and axis positions for the Blender layer
    place = next(a for a in doc["actions"] if a["kind"] == "place")
    assert place["drops"] and place["axis"]
    # precedence of the dependency matrix holds in the written plan
    places = {a["ply"]: a for a in doc["actions"] if a["kind"] == "place"}
    for before, after in doc["precedence"]:
        assert places[after]["start_s"] >= places[before]["end_s"] - 1e-6


@pytest.mark.slow
def test_cli_plan_writes_plan_pddl_gantt(tmp_path):
    out, pddl, png = tmp_path / "plan.json", tmp_path / "pddl", tmp_path / "gantt.png"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "plan",
            "--no-verify",
            "--no-workspace-model",
            str(SAMPLE),
            "--approach",
            "simple",
            "--out",
            str(out),
            "--pddl",
            str(pddl),
            "--gantt",
            str(png),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "makespan" in r.stdout and "traditional" in r.stdout and "planner time" in r.stdout
    doc = load_plan(out)
    assert doc["approach"] == "simple"
    domain = (pddl / "simple_domain.pddl").read_text()
    assert "(:requirements" in domain and "total_time" in domain
    assert "(:goal" in (pddl / "simple_problem.pddl").read_text()
    # the files are real PDDL: UP's own reader parses them back into the same model
    from unified_planning.io import PDDLReader

    back = PDDLReader().parse_problem(str(pddl / "simple_domain.pddl"), str(pddl / "simple_problem.pddl"))
    assert doc["planner"]["model_actions"] == len(back.actions)
    assert len(back.goals) >= 1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_cli_compare(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "compare",
            "--no-verify",
            "--no-workspace-model",
            str(SAMPLE),
            "--approaches",
            "traditional,simple,parallel",
            "--out-dir",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    runs = {x["approach"]: x for x in json.loads((tmp_path / "compare.json").read_text())["runs"]}
    assert set(runs) == {"traditional", "simple", "parallel"}
    assert runs["traditional"]["ratio"] == 1.0
    assert runs["parallel"]["makespan_s"] < runs["traditional"]["makespan_s"]
    for name in runs:
        load_plan(tmp_path / f"plan_{name}.json")
        assert (tmp_path / f"gantt_{name}.png").stat().st_size > 1000
    assert "| parallel |" in r.stdout


def test_traditional_is_the_plybook_order(instance):
    doc = plan_instance(instance, approach="traditional")
    picks = [a["ply"] for a in doc["actions"] if a["kind"] == "pick"]
    assert picks == list(instance.plies)
    assert doc["assignment"] == {p: instance.options_of(p)[0].index for p in instance.plies}
    assert doc["baseline"]["ratio"] == 1.0
    # strictly sequential: each pick starts when the previous ply's last return has ended
    ends = {}
    for a in doc["actions"]:
        ends[a["ply"]] = max(ends.get(a["ply"], 0.0), a["end_s"])
    starts = [a for a in doc["actions"] if a["kind"] == "pick"]
    for prev, nxt in zip(starts, starts[1:], strict=False):
        assert nxt["start_s"] == pytest.approx(ends[prev["ply"]])
