"""Faults of the planning chain: no Java, ENHSP crashing or talking garbage, invalid plans, time-outs,
unsolvable cells. Each must give one clear error (exit 2 on the CLI), no partial plan, no Java left."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from plyteam.core.base.errors import PlanningError
from plyteam.core.checks.schedule_check import check_schedule
from plyteam.core.model.instance import Instance, Option
from plyteam.core.model.plan import load_plan
from plyteam.core.planning import enhsp_runner, solve
from plyteam.core.planning.enhsp_models import build_model

pytestmark = pytest.mark.java
REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "semicylinder" / "plybook.json"
JAVA = shutil.which("java")


def tiny(n: int = 2, k: int = 1) -> Instance:
    opts = []
    for i in range(n):
        opts.append(
            tuple(
                Option(
                    j * 2 + r,
                    (rob,),
                    (f"{rob}.G1",),
                    "single",
                    2 + 0.1 * i + 0.3 * j,
                    5 + 0.2 * j + 0.1 * r + 0.05 * i,
                    (3 + 0.1 * j,),
                )
                for j in range(k)
                for r, rob in enumerate(("R1", "R2"))
            )
        )
    plies = tuple(f"P{i}" for i in range(n))
    return Instance("tiny", ("R1", "R2"), plies, tuple(opts), ())


def fake_java(tmp_path: Path, body: str) -> str:
    """A ``java`` earlier on PATH: fault injection around (or instead of) the real one."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    script = bin_dir / "java"
    script.write_text("#!/bin/sh\n" + body.replace("REAL_JAVA", JAVA or "false"))
    script.chmod(0o755)
    return f"{bin_dir}{os.pathsep}{os.environ['PATH']}"


# find the plan file argument (-sp FILE) of the ENHSP command line
SP = 'plan=""; prev=""; for a in "$@"; do [ "$prev" = "-sp" ] && plan="$a"; prev="$a"; done\n'


@pytest.fixture(autouse=True)
def _no_java_left():
    yield
    assert enhsp_runner._children_running_enhsp() == []


def test_no_java_runtime(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(PlanningError, match="no Java runtime"):
        solve("parallel", tiny())


def test_enhsp_crash_is_reported():
    # a real ENHSP crash: a malformed setting makes it die with a Java exception
    model = build_model(tiny(), "parallel")
    with pytest.raises(PlanningError, match="ENHSP crashed: .*NumberFormatException"):
        enhsp_runner.run(
            model.problem, "enhsp", time_limit_s=30, what="tiny", params="-h hadd -s WAStar -wh x1"
        )


def test_enhsp_garbage_is_reported(monkeypatch, tmp_path):
    path = fake_java(
        tmp_path, SP + 'printf "(fly-to-the-moon r1)\\n(sing)\\n" > "$plan"\necho "Problem Solved"\n'
    )
    monkeypatch.setenv("PATH", path)
    with pytest.raises(PlanningError, match="ENHSP returned output UP cannot read"):
        solve("parallel", tiny())


@pytest.mark.slow
def test_plan_failing_validation_is_rejected(monkeypatch, tmp_path):
    # the real ENHSP plans, then its first step is lost: the plan no longer replays in UP's validator
    path = fake_java(tmp_path, SP + 'REAL_JAVA "$@"; rc=$?\nsed -i "1d" "$plan"\nexit $rc\n')
    monkeypatch.setenv("PATH", path)
    with pytest.raises(PlanningError, match="failed UP's plan validator"):
        solve("parallel", tiny())


def test_time_limit_falls_back_to_traditional_labelled(capsys):
    inst = tiny(8, k=2)
    s = solve("parallel", inst, engine="enhsp-opt", time_limit_s=1.0)
    assert s.planner["status"] == "timeout-fallback-traditional"
    assert s.approach == "traditional"
    assert check_schedule(inst, s) == []
    assert s.makespan_s == pytest.approx(solve("traditional", inst).makespan_s)
    assert "returning the traditional plan" in capsys.readouterr().err


@pytest.mark.slow
def test_anytime_time_limit_returns_best_so_far():
    inst = tiny(6, k=1)
    s = solve("parallel", inst, engine="enhsp-any", time_limit_s=10.0)
    assert s.approach == "parallel"
    assert s.planner["status"] in ("timeout", "anytime-complete")
    assert s.planner["plans_found"] >= 1
    assert check_schedule(inst, s) == []
    assert s.makespan_s < solve("traditional", inst).makespan_s


def _cli(args, env=None, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "plyteam.core", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=300,
    )


def _java_with_marker(marker: str) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if marker.encode() in (d / "environ").read_bytes():
                    found.append(int(d.name))
            except OSError:
                pass
    return found


@pytest.mark.slow
def test_cli_faults_exit_2_one_line_no_file_no_java_left(tmp_path):
    out = tmp_path / "plan.json"
    # no Java on PATH
    env = {**os.environ, "PATH": str(tmp_path)}
    r = _cli(
        [
            "plan",
            "--no-verify",
            "--no-workspace-model",
            str(SAMPLE),
            "--approach",
            "parallel",
            "--out",
            str(out),
        ],
        env=env,
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "no Java runtime" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
    # a team-only ply in a one-robot cell cannot be scheduled
    cell = json.loads((SAMPLE.parent / "cell.json").read_text())
    cell["robots"] = cell["robots"][:1]
    (tmp_path / "cell1.json").write_text(json.dumps(cell))
    r = _cli(
        [
            "plan",
            "--no-verify",
            "--no-workspace-model",
            str(SAMPLE),
            "--cell",
            str(tmp_path / "cell1.json"),
            "--out",
            str(out),
        ]
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.strip().count("\n") == 0
    assert "P01" in r.stderr and not out.exists()
    # a time-out of the optimal engine: labelled fallback, and the Java process is gone afterwards
    marker = f"PLYTEAM_TEST_{uuid.uuid4().hex}"
    r = _cli(
        [
            "plan",
            "--no-verify",
            "--no-workspace-model",
            str(SAMPLE),
            "--engine",
            "enhsp-opt",
            "--time-limit",
            "2",
            "--out",
            str(out),
        ],
        env={**os.environ, marker: "1"},
    )
    assert r.returncode == 0, r.stderr
    assert "returning the traditional plan" in r.stderr
    fallback = load_plan(out)  # schema-valid
    assert fallback["planner"]["status"] == "timeout-fallback-traditional"
    assert fallback["approach"] == "traditional" and fallback["requested_approach"] == "parallel"
    assert _java_with_marker(marker) == []
