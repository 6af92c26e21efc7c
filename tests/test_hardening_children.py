"""Child processes die with plyteam (even on SIGKILL), a planner killed from outside is reported as killed,
and PDDL numbers are plain decimals at the extremes of the accepted ranges."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from plyteam.core.base import children
from plyteam.core.model.instance import Instance, Option
from plyteam.core.planning.run import write_pddl

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "semicylinder" / "plybook.json"


def _with_marker(marker: str) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ours = (
                    marker.encode() in (d / "environ").read_bytes()
                    and b"java" in (d / "cmdline").read_bytes()
                )
                if ours and (d / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                    found.append(int(d.name))
            except OSError:
                pass
    return found


def _wait(predicate, timeout_s: float) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if predicate():
            return True
        time.sleep(0.1)
    return False


def _start_long_plan(tmp_path: Path, marker: str) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "plan",
            "--no-verify",
            "--no-workspace-model",
            str(SAMPLE),
            "--engine",
            "enhsp-opt",
            "--time-limit",
            "120",
            "--out",
            str(tmp_path / "plan.json"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, marker: "1"},
        cwd=REPO.parent,
    )


@pytest.mark.slow
@pytest.mark.java
@pytest.mark.parametrize("trial", range(3))
def test_sigkill_of_plyteam_plan_takes_the_enhsp_jvm_with_it(tmp_path, trial):
    marker = f"PLYTEAM_TEST_{uuid.uuid4().hex}"
    proc = _start_long_plan(tmp_path, marker)
    try:
        assert _wait(lambda: _with_marker(marker), 60), "ENHSP never started"
        proc.kill()  # SIGKILL: plyteam runs no clean-up code at all
        proc.wait()
        assert _wait(lambda: not _with_marker(marker), 10), f"orphaned JVM: {_with_marker(marker)}"
    finally:
        for pid in _with_marker(marker):
            os.kill(pid, signal.SIGKILL)
    assert not (tmp_path / "plan.json").exists()


@pytest.mark.slow
@pytest.mark.java
def test_enhsp_killed_from_outside_is_reported_as_killed(tmp_path):
    marker = f"PLYTEAM_TEST_{uuid.uuid4().hex}"
    proc = _start_long_plan(tmp_path, marker)
    assert _wait(lambda: _with_marker(marker), 60), "ENHSP never started"
    for pid in _with_marker(marker):
        os.kill(pid, signal.SIGKILL)
    _out, err = proc.communicate(timeout=120)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "ENHSP was killed (SIGKILL) from outside plyteam" in lines[0]
    assert not (tmp_path / "plan.json").exists()


def test_a_child_with_the_death_signal_dies_when_its_parent_is_killed(tmp_path):
    """The hook itself: a middle process starts ``sleep`` with it, then is SIGKILLed."""
    pidfile = tmp_path / "sleep.pid"
    code = (
        "import subprocess, sys, time\n"
        "from plyteam.core.base.children import die_with_parent\n"
        "p = subprocess.Popen(['sleep', '60'], preexec_fn=die_with_parent, start_new_session=True)\n"
        f"open({str(pidfile)!r}, 'w').write(str(p.pid))\n"
        "time.sleep(60)\n"
    )
    middle = subprocess.Popen([sys.executable, "-c", code], cwd=REPO.parent)
    assert _wait(lambda: pidfile.exists() and pidfile.read_text().strip(), 30)
    pid = int(pidfile.read_text())
    middle.kill()
    middle.wait()

    def gone() -> bool:
        try:
            return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) == "Z"
        except OSError:
            return True

    assert _wait(gone, 10)


def test_killed_by_names_the_signal():
    assert children.killed_by(-9) == "SIGKILL"
    assert children.killed_by(-15) == "SIGTERM"
    assert children.killed_by(0) is None and children.killed_by(2) is None


def test_pddl_numbers_are_plain_decimals_at_the_range_limits(tmp_path):
    """Durations at the extremes the validated cell allows (a day, a millisecond) stay plain decimal."""
    opts = (
        tuple([Option(0, ("R1",), ("R1.G1",), "single", 86_400.0, 0.001, (123_456.789,))]),
        tuple([Option(0, ("R2",), ("R2.G1",), "single", 1e-3, 3600.5, (1e5,))]),
    )
    inst = Instance("extremes", ("R1", "R2"), ("P0", "P1"), opts, ())
    files = write_pddl(inst, "parallel", tmp_path)
    text = "".join(Path(f).read_text() for f in files)
    assert "86400" in text and "123456.789" in text
    assert not re.search(r"\d[eE][-+]?\d", text)


def _batch_children(marker: str) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ours = marker.encode() in (d / "environ").read_bytes()
                ours = ours and b"plyteam_addon.sim.batch" in (d / "cmdline").read_bytes()
                if ours and (d / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                    found.append(int(d.name))
            except OSError:
                pass
    return found


def _start_simulate(tmp_path: Path, marker: str) -> subprocess.Popen:
    from sim_plans import make_plan

    plan = tmp_path / "plan.json"
    make_plan(plan, ["P07"], ["R1"])
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "simulate",
            str(plan),
            "--few-plies",
            "--out",
            str(tmp_path / "v.avi"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, marker: "1"},
        cwd=REPO.parent,
    )


@pytest.mark.bpy
def test_sigkill_of_plyteam_simulate_takes_the_blender_child_with_it(tmp_path):
    marker = f"PLYTEAM_TEST_{uuid.uuid4().hex}"
    proc = _start_simulate(tmp_path, marker)
    try:
        assert _wait(lambda: _batch_children(marker), 60), (
            proc.stderr.read() if proc.poll() is not None else ""
        )
        proc.kill()
        proc.wait()
        assert _wait(lambda: not _batch_children(marker), 10), (
            f"orphaned Blender child: {_batch_children(marker)}"
        )
    finally:
        for pid in _batch_children(marker):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.bpy
def test_blender_child_killed_from_outside_is_reported_as_killed(tmp_path):
    marker = f"PLYTEAM_TEST_{uuid.uuid4().hex}"
    proc = _start_simulate(tmp_path, marker)
    assert _wait(lambda: _batch_children(marker), 60)
    for pid in _batch_children(marker):
        os.kill(pid, signal.SIGKILL)
    _out, err = proc.communicate(timeout=120)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == 2, err
    assert (
        len(lines) == 1 and "the Blender simulation was killed (SIGKILL) from outside plyteam" in lines[0]
    ), err
    assert not (tmp_path / "v.avi").exists() and not list(tmp_path.glob(".v.avi.*"))


@pytest.mark.java
def test_an_exit_without_plan_or_proof_is_not_reported_as_unsolvable(tmp_path, monkeypatch):
    """A 'java' that prints nothing useful and exits 0: UP calls that a proof; plyteam does not."""
    from instance_helpers import single
    from plyteam.core.base.errors import PlanningError
    from plyteam.core.planning import solve

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "java").write_text("#!/bin/sh\necho 'something else entirely'\nexit 0\n")
    (bin_dir / "java").chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    inst = Instance(
        "t",
        ("R1", "R2"),
        ("P0", "P1"),
        ((single(0, "R1"), single(1, "R2")), (single(0, "R1"), single(1, "R2"))),
        (),
    )
    with pytest.raises(
        PlanningError, match="ended without a plan and without proving there is none: something else entirely"
    ):
        solve("parallel", inst, time_limit_s=20)


def test_the_enhsp_jvm_gets_a_heap_limit_and_the_users_options_win(monkeypatch):
    import types

    from plyteam.core.base.errors import PlanningError
    from plyteam.core.planning import enhsp_runner

    # what UP's runner starts inside children.tied sees the variables, and only inside it
    shell = types.SimpleNamespace(subprocess=subprocess)
    monkeypatch.delenv("JDK_JAVA_OPTIONS", raising=False)
    monkeypatch.delenv("PLYTEAM_ENHSP_HEAP", raising=False)
    with children.tied(shell, enhsp_runner.jvm_options()) as started:
        out = shell.subprocess.Popen(
            ["sh", "-c", "echo $JDK_JAVA_OPTIONS"], stdout=subprocess.PIPE, text=True
        )
        seen = out.communicate()[0].strip()
    assert seen == f"-Xmx{enhsp_runner.HEAP}" and len(started) == 1
    assert shell.subprocess is subprocess  # restored
    monkeypatch.setenv("JDK_JAVA_OPTIONS", "-Xmx3g")
    monkeypatch.setenv("PLYTEAM_ENHSP_HEAP", "1g")
    assert enhsp_runner.jvm_options() == {"JDK_JAVA_OPTIONS": "-Xmx1g -Xmx3g"}  # the last -Xmx counts
    monkeypatch.setenv("PLYTEAM_ENHSP_HEAP", "lots")
    with pytest.raises(PlanningError, match="PLYTEAM_ENHSP_HEAP"):
        enhsp_runner.jvm_options()
