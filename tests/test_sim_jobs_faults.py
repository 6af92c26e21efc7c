"""Faults of a job-split run (issue 22), on the real Dask LocalCluster and Blender children, by pid.

* a bake whose Blender child dies (killed by its pid at every attempt, the retry included): the run
  names the ply, exits 1, and keeps the other ply's measured result in the typed report;
* Ctrl-C (SIGINT to the plyteam process): exit 2, no report, and every process the run started (the
  cluster's nanny and worker processes, their Blender children) is gone.

Two plies of the sample on a coarse cloth (``--quick``: the path, not the physics, is under test).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import pytest

pytest.importorskip("bpy")
psutil = pytest.importorskip("psutil")

from plyteam.core.model.kinds import Verdict  # noqa: E402
from plyteam.core.model.report import load_report  # noqa: E402
from sim_plans import make_plan  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.slow]
PLIES = ["P22", "P23"]


def _start(plan, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, BLENDER_USER_RESOURCES=tempfile.mkdtemp(prefix="plyteam-bur-"))
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "simulate",
            str(plan),
            "--jobs",
            "--workers",
            "2",
            "--quick",
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # as from a terminal: SIGINT at its default disposition (see test_sim_interrupt.py)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _descendants(pid: int) -> list:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _bakes_of(procs: list, ply: str | None = None) -> list:
    def is_bake(p) -> bool:
        try:
            cmd = p.cmdline()
        except psutil.Error:
            return False
        return (
            "plyteam.plyteam_addon.sim.batch" in cmd and "--bake-ply" in cmd and (ply is None or ply in cmd)
        )

    return [p for p in procs if is_bake(p)]


def test_a_failing_bake_names_its_ply_exits_1_and_keeps_the_others_results(tmp_path):
    plan = tmp_path / "plan.json"
    make_plan(plan, PLIES, ["R1", "R2"], pair=False)
    report = tmp_path / "simulation.json"
    proc = _start(plan, "--report", str(report))
    killed: list = []

    def kill_every_bake_of_p23() -> None:  # a Blender crash at every attempt, the retry too
        while proc.poll() is None:
            for p in _bakes_of(_descendants(proc.pid), "P23"):
                if p.pid not in {k.pid for k in killed}:
                    killed.append(p)
                    p.kill()
            time.sleep(0.2)

    killer = threading.Thread(target=kill_every_bake_of_p23, daemon=True)
    killer.start()
    out, err = proc.communicate(timeout=900)
    killer.join(5)
    assert len(killed) == 2, f"expected the bake and its one retry to be killed: {killed}\n{out}\n{err}"
    assert proc.returncode == 1, (out, err)
    assert "FAILED: bake:P23: bake of ply P23 failed: exit -9" in out, out
    rep = load_report(report)  # schema-valid, typed
    assert [f.ply for f in rep.failed_plies] == ["P23"] and rep.failed_plies[0].verdict is Verdict.FAILED
    assert "exit -9" in rep.failed_plies[0].reason and any(
        f.startswith("ply P23: bake job") for f in rep.flagged
    )
    kept = rep.ply("P22")  # the other ply's bake and its checks are kept
    assert kept.deviation_rms_mm is not None and kept.frames.grip >= 1
    assert rep.summary.plies == 2 and not rep.ok
    assert rep.jobs is not None and set(rep.jobs.failed) == {"bake:P23"}
    bakes = {b.ply: b for b in rep.jobs.bakes}
    assert bakes["P22"].timings_s is not None and bakes["P22"].failed is None
    assert bakes["P23"].timings_s is None and "P23" in (bakes["P23"].failed or "")
    assert not [p for p in killed if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]


def test_ctrl_c_ends_every_job_and_leaves_no_blender_process(tmp_path):
    plan = tmp_path / "plan.json"
    make_plan(plan, PLIES, ["R1", "R2"], pair=False)
    report = tmp_path / "simulation.json"
    proc = _start(plan, "--report", str(report))
    deadline = time.monotonic() + 300
    while not _bakes_of(_descendants(proc.pid)) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    started = _descendants(proc.pid)  # the cluster's processes and the Blender children baking
    bakes = _bakes_of(started)
    assert bakes, "no bake job's Blender child started"
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)  # what Ctrl-C sends to the command
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 2, (out, err)
    assert "interrupted" in err, err
    _, alive = psutil.wait_procs(started, timeout=30)
    assert not alive, f"outlived the run: {[(p.pid, p.cmdline()[:4]) for p in alive if p.is_running()]}"
    assert not report.exists()


def test_a_render_job_without_the_cache_of_a_ply_it_shows_is_refused_by_name(tmp_path):
    """A render job replays the plies it shows; a ply whose cloth moves within its range and has no
    cache is bad input: one line naming the ply, exit 2, no video (a ply whose cloth starts after the
    range lies flat as built instead: the end-to-end jobs runs render such ranges)."""
    plan = tmp_path / "plan.json"
    make_plan(plan, ["P22"], ["R2"], pair=False)
    caches = tmp_path / "caches"
    caches.mkdir()
    out = tmp_path / "part.avi"
    env = dict(os.environ, BLENDER_USER_RESOURCES=tempfile.mkdtemp(prefix="plyteam-bur-"))
    r = subprocess.run(
        [sys.executable, "-m", "plyteam.plyteam_addon.sim.batch", str(plan), "--quick", "--no-checks"]
        + ["--cache-dir", str(caches), "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert r.returncode == 2, (r.stdout[-500:], r.stderr[-500:])
    errors = [ln for ln in r.stderr.splitlines() if "error:" in ln]
    assert len(errors) == 1 and "no cache of ply P22, whose cloth moves from frame" in errors[0], r.stderr
    assert "Traceback" not in r.stderr and not out.exists()
