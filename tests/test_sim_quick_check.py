"""``plyteam simulate --quick`` checks the plan while its Blender child starts (issue 22, item 5).

The child publishes its outputs only once it reads the parent's ``ok``; a plan the check refuses stops
the child and is refused with the same one line as without ``--quick``, nothing written. The continuous
check of the robots' motion comes from the parent too, on the next line.
"""

from __future__ import annotations

import copy
import io
import json
import subprocess
import sys
import types
from pathlib import Path

import pytest
from plyteam.core.base import atomic, validation
from plyteam.core.base.errors import PlyteamError
from plyteam.core.cli.commands.simulate import in_thread
from plyteam.core.cli.main import main
from plyteam.core.model.report import ContinuousCheck
from plyteam.plyteam_addon.sim.batch import await_plan_check, parent_continuous

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "semicylinder" / "plybook.json"


def _publish(tmp_path: Path, stdin: str, monkeypatch) -> Path:
    """Write an output in a transaction that waits for the plan check, as the child does."""
    monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    out = tmp_path / "simulation.json"
    with atomic.transaction():
        atomic.write_json(out, {"ok": True})
        await_plan_check()
    return out


def test_the_child_publishes_after_the_checks_ok(tmp_path, monkeypatch):
    assert json.loads(_publish(tmp_path, "ok\n", monkeypatch).read_text()) == {"ok": True}


@pytest.mark.parametrize("stdin", ["", "no\n", "okay\n"], ids=["parent gone", "refused", "not ok"])
def test_the_child_publishes_nothing_without_the_checks_ok(tmp_path, monkeypatch, stdin):
    with pytest.raises(PlyteamError, match="the plan check did not pass; no video written"):
        _publish(tmp_path, stdin, monkeypatch)
    assert list(tmp_path.iterdir()) == []  # not the output, nor its temporary file


FOUND = ContinuousCheck("sweep", 500.0, {"R1": None}, (), (), (), (), (), 17)


def test_the_child_takes_the_parents_continuous_check_after_its_ok(monkeypatch):
    line = json.dumps({"continuous": FOUND.to_json(), "cpu_s": 1.25})
    monkeypatch.setattr(sys, "stdin", io.StringIO(f"ok\n{line}\n"))
    info = types.SimpleNamespace(timings={})
    assert parent_continuous(info) == FOUND
    assert info.timings == {"continuous_check_cpu_s": 1.25, "continuous_check_in": "parent"}


@pytest.mark.parametrize(
    "stdin", ["ok\n", "ok\n{}\n", "ok\nnot json\n"], ids=["parent gone", "no check", "not json"]
)
def test_the_child_publishes_nothing_without_the_parents_continuous_check(tmp_path, monkeypatch, stdin):
    monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    out = tmp_path / "simulation.json"
    with (
        pytest.raises(PlyteamError, match="continuous check did not arrive; no video written"),
        atomic.transaction(),
    ):
        atomic.write_json(out, {"ok": True})
        parent_continuous(types.SimpleNamespace(timings={}))
    assert list(tmp_path.iterdir()) == []


def test_the_parents_checks_run_in_a_thread_that_sees_the_allowed_paths(tmp_path):
    """The checks read the plybook's meshes, which ``--allow-path`` may place outside its folder: the
    thread runs in the command's context (a new thread would start with the variables' defaults)."""
    seen = []
    with validation.allowed_paths([tmp_path]):
        thread, failed = in_thread(lambda: seen.append(validation._allowed.get()))
        thread.join()
    assert seen == [(tmp_path.resolve(),)] and failed == []
    thread, failed = in_thread(lambda: 1 / 0)
    thread.join()
    assert len(failed) == 1 and isinstance(failed[0], ZeroDivisionError)


@pytest.mark.bpy
@pytest.mark.slow
def test_quick_refuses_a_plan_the_check_refuses_with_its_child_started(tmp_path, capsys, monkeypatch):
    """A schedule whose robot starts its next pick while it returns: refused in one line (the same as
    tests/test_hardening_plans.py's, there before Blender starts), the child stopped, nothing written."""
    plan = tmp_path / "plan.json"
    assert (
        main(
            [
                "plan",
                "--no-verify",
                "--no-workspace-model",
                str(SAMPLE),
                "--approach",
                "traditional",
                "--out",
                str(plan),
            ]
        )
        == 0
    )
    doc = json.loads(plan.read_text())
    doc = dict(copy.deepcopy(doc), plybook=str(SAMPLE), cell=str(SAMPLE.parent / "cell.json"))
    robot = doc["actions"][0]["robots"][0]
    lane = sorted((a for a in doc["actions"] if robot in a["robots"]), key=lambda a: a["start_s"])
    k = next(i for i, a in enumerate(lane) if a["kind"] == "return")
    next(a for a in lane[k + 1 :] if a["kind"] == "pick")["start_s"] = lane[k]["start_s"]
    plan.write_text(json.dumps(doc))
    capsys.readouterr()

    started: list[subprocess.Popen] = []
    real = subprocess.Popen

    def spy(*args, **kwargs):  # the real child, recorded
        started.append(real(*args, **kwargs))
        return started[-1]

    monkeypatch.setattr(subprocess, "Popen", spy)
    out = tmp_path / "out" / "v.avi"
    code = main(["simulate", str(plan), "--quick", "--out", str(out)])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert code == 2 and len(err) == 1 and "overlaps" in err[0], err
    assert len(started) == 1 and "--await-plan-check" in started[0].args
    assert started[0].poll() is not None  # stopped and reaped
    assert not out.parent.exists() or list(out.parent.iterdir()) == []
