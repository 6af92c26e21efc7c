"""The Workbench (OpenGL) probe: which child process runs it, and that its script reads its output path
the way both children pass it."""

from __future__ import annotations

import subprocess
import sys

import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

from plyteam.plyteam_addon.render.video import opengl_available, probe_command  # noqa: E402

pytestmark = pytest.mark.bpy


def test_the_bpy_module_probes_with_its_own_python():
    assert bpy.app.binary_path == ""  # what the bpy module reports (a Blender build reports its executable)
    cmd = probe_command("/tmp/p.png")
    assert cmd[0] == sys.executable and cmd[1] == "-c" and cmd[-1] == "/tmp/p.png"


def test_inside_blender_the_probe_runs_blender_in_background_not_its_bundled_python():
    blender = "/opt/blender-5.0/blender"
    bundled = "/opt/blender-5.0/5.0/python/bin/python3.11"
    cmd = probe_command("/tmp/p.png", binary_path=blender, executable=bundled)
    assert cmd[0] == blender and bundled not in cmd
    assert cmd[1:4] == ["-b", "--factory-startup", "--python-exit-code"]
    assert cmd[cmd.index("--python-expr") - 2 : cmd.index("--python-expr")] == ["--python-exit-code", "1"]
    assert cmd[-2:] == ["--", "/tmp/p.png"]
    # a bpy module whose binary_path were its own Python still probes with -c
    assert probe_command("/tmp/p.png", binary_path=sys.executable)[1] == "-c"


def test_the_probe_script_finds_its_output_after_the_double_dash(tmp_path):
    if not opengl_available():
        pytest.skip("no OpenGL driver here: the probe cannot render")
    cmd = probe_command(
        str(tmp_path / "p.png"), binary_path="/opt/blender/blender", executable=sys.executable
    )
    script = cmd[cmd.index("--python-expr") + 1]
    # Blender hands the script its own argv (blender -b ... -- PNG); run the same script with that tail
    r = subprocess.run(
        [sys.executable, "-c", script, "--factory-startup", "--", str(tmp_path / "p.png")],
        capture_output=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "p.png").stat().st_size > 0
