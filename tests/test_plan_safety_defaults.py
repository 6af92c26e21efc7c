"""Safety is the default of ``plyteam plan`` (issue 20, item 4): the workspace model on and the motion
check on; ``--no-workspace-model`` / ``--no-verify`` opt out and the plan says "not verified" in its
JSON and on the console; where the motion check cannot start (no bpy) the plan still comes, saying that
the check did not run and why."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from plyteam.core.model.plan import load_plan

BOOK = Path(__file__).resolve().parent / "data" / "addon_three_plies" / "plybook.json"
SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "semicylinder" / "plybook.json"

#: runs ``plyteam plan`` in a Python where ``import bpy`` fails, as on a machine without Blender's module
NO_BPY = """
import sys
class _NoBpy:
    def find_spec(self, name, path=None, target=None):
        if name == "bpy" or name.startswith("bpy."):
            raise ModuleNotFoundError("No module named 'bpy'")
        return None
sys.meta_path.insert(0, _NoBpy())
from plyteam.core.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def _plan(tmp_path: Path, *flags: str, book: Path = BOOK, no_bpy: bool = False) -> tuple[dict, str]:
    out = tmp_path / "plan.json"
    head = [sys.executable, "-c", NO_BPY] if no_bpy else [sys.executable, "-m", "plyteam.core"]
    cmd = [*head, "plan", str(book), "--approach", "traditional", "--out", str(out), *flags]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stderr
    return load_plan(out), proc.stdout + proc.stderr  # load_plan checks the schema


def test_without_bpy_the_blender_check_does_not_run_and_the_plan_says_so(tmp_path):
    # the Blender motion check asked for on a machine without bpy (the default check runs without it)
    doc, console = _plan(tmp_path, "--motion-check", "blender", book=SAMPLE, no_bpy=True)
    checks = doc["checks"]
    assert checks["spatial_conflicts"]["workspace_model"] is True  # planned around the arms' workspaces
    assert checks["spatial_conflicts"]["ok"] is True
    motion = checks["motion"]
    assert motion["verified"] is False and motion["outcome"] == "not run"
    assert "bpy" in motion["reason"]
    assert checks["safety"]["verified"] is False and checks["safety"]["workspace_model"] is True
    assert "NOT VERIFIED" in console and "bpy" in console
    assert "planner" in doc and "verify" not in doc["planner"]  # no loop ran


def test_no_verify_says_not_verified_in_the_json_and_on_the_console(tmp_path):
    doc, console = _plan(tmp_path, "--no-verify")
    motion = doc["checks"]["motion"]
    assert motion == {
        "verified": False,
        "outcome": "not run",
        "collisions": None,
        "reason": "not asked for (--no-verify)",
    }
    assert doc["checks"]["safety"]["verified"] is False
    assert "safety       NOT VERIFIED: " in console and "--no-verify" in console


def test_no_workspace_model_says_not_verified(tmp_path):
    doc, console = _plan(tmp_path, "--no-workspace-model", "--no-verify", book=SAMPLE)
    safety = doc["checks"]["safety"]
    assert safety["workspace_model"] is False and safety["verified"] is False
    assert any("--no-workspace-model" in why for why in safety["not_verified"])
    assert doc["checks"]["spatial_conflicts"]["workspace_model"] is False
    assert "--no-workspace-model" in console


def test_the_old_opt_in_flags_are_accepted_and_say_they_are_the_default(tmp_path):
    doc, console = _plan(tmp_path, "--workspace-model", "--no-verify", book=SAMPLE)
    assert doc["checks"]["spatial_conflicts"]["workspace_model"] is True
    assert "--workspace-model is the default now" in console


def test_contradicting_flags_are_refused_with_one_line(tmp_path):
    out = tmp_path / "plan.json"
    cmd = [
        sys.executable,
        "-m",
        "plyteam.core",
        "plan",
        str(BOOK),
        "--verify",
        "--no-verify",
        "--out",
        str(out),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 2 and "contradict" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


@pytest.mark.bpy
@pytest.mark.slow
def test_the_default_plan_runs_the_motion_check(tmp_path):
    doc, console = _plan(tmp_path)
    motion = doc["checks"]["motion"]
    assert motion["outcome"] != "not run" and "reason" not in motion
    v = doc["planner"]["verify"]
    assert v["iterations"][0]["check_wall_s"] > 0  # the child ran
    assert motion["verified"] is (v["outcome"] == "clean")
    assert doc["checks"]["safety"]["motion"] is motion["verified"]
    assert ("safety       verified" in console) is doc["checks"]["safety"]["verified"]
    json.dumps(doc)


@pytest.mark.slow
def test_the_continuous_motion_check_verifies_without_bpy(tmp_path):
    """``--motion-check continuous`` runs core.checks.clearance in the planning process: a machine
    without Blender's module still gets a verified plan, and the plan names the check that ran."""
    doc, console = _plan(tmp_path, "--motion-check", "continuous", no_bpy=True)
    motion = doc["checks"]["motion"]
    assert motion["outcome"] == "clean" and motion["verified"] is True, motion
    assert doc["planner"]["verify"]["check"].startswith("conservative advancement")
    assert doc["checks"]["safety"]["verified"] is True
    assert "NOT VERIFIED" not in console


@pytest.mark.slow
def test_the_default_plan_runs_the_continuous_check_without_bpy(tmp_path):
    """The default motion check is the continuous one: a plan made without Blender's module is verified,
    and names the check that ran."""
    doc, console = _plan(tmp_path, no_bpy=True)
    motion = doc["checks"]["motion"]
    assert motion["outcome"] == "clean" and motion["verified"] is True, motion
    assert doc["planner"]["verify"]["check"].startswith("conservative advancement")
    assert "NOT VERIFIED" not in console


def test_an_unknown_motion_check_is_refused_in_one_line(tmp_path):
    out = tmp_path / "plan.json"
    cmd = [
        sys.executable,
        "-m",
        "plyteam.core",
        "plan",
        str(BOOK),
        "--motion-check",
        "sampled",
        "--out",
        str(out),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 2 and "--motion-check" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()
