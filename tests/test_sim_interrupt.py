"""An interrupted `plyteam simulate`: one message, exit 2, no video, no temporary file, no Blender left."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

pytest.importorskip("bpy")

from sim_plans import make_plan  # noqa: E402

pytestmark = pytest.mark.bpy


def test_ctrl_c_during_the_render_leaves_nothing_behind(tmp_path):
    plan = tmp_path / "plan.json"
    make_plan(plan, ["P07"], ["R1"])
    out = tmp_path / "out" / "video.avi"
    env = dict(os.environ, BLENDER_USER_RESOURCES=tempfile.mkdtemp(prefix="plyteam-bur-"))
    # 4 process seconds a video second: five times the default's frames, so the render still has most of
    # its frames ahead when the signal comes (with the default's 36 frames a loaded machine delivered the
    # "rendered frame" line after the whole render had finished, and the command exited 0)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "simulate",
            str(plan),
            "--few-plies",
            "--time-scale",
            "4",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # as from a terminal: Ctrl-C's disposition is the default (a process started in the background by
        # a non-interactive shell, or a test run under such a parent, inherits SIGINT ignored, and then the
        # command rightly cannot be interrupted)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert proc.stdout is not None
    for line in proc.stdout:  # wait until Blender is writing the video
        if "rendered frame" in line:
            break
    else:
        pytest.fail(f"the render never started: {proc.stderr.read() if proc.stderr else ''}")
    proc.send_signal(signal.SIGINT)  # what Ctrl-C sends to the command
    _, err = proc.communicate(timeout=120)
    ignored = next(ln for ln in Path("/proc/self/status").read_text().splitlines() if ln.startswith("SigIgn"))
    assert proc.returncode == 2, f"the command was not interrupted (this test process: {ignored})"
    assert err.strip().splitlines() == ["plyteam simulate: interrupted; no output written"]
    leftovers = sorted(p.name for p in out.parent.iterdir()) if out.parent.exists() else []
    assert leftovers == [], leftovers
    ps = subprocess.run(["pgrep", "-f", f"plyteam_addon.sim.batch {plan}"], capture_output=True, text=True)
    assert ps.stdout.strip() == "", "the Blender child outlived the command"
