"""``plyteam simulate --quick``: a smoke test of the whole path on a coarse cloth that says so (issue 22).

The numbers are worked out from the options by hand: 6 fps at 40× is 6.67 s of process time a frame,
in steps of at most 0.1 s: 67 solver steps a frame; the ply remeshed at 125 mm: P22 is a 400 mm square,
three to four edges a side (the remesher keeps a floor of vertices: 33, mean edge 91 mm), so its mean edge
lies between 4x the calibrated 20 mm and 1.2x the quick 125 mm.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("bpy")

from sim_plans import make_plan  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.slow]


def test_quick_runs_the_path_on_a_coarse_cloth_and_says_it_is_not_calibrated(tmp_path):
    plan = tmp_path / "plan.json"
    make_plan(plan, ["P22"], ["R2"], pair=False)
    out = tmp_path / "video.avi"
    r = subprocess.run(
        [sys.executable, "-m", "plyteam.core", "simulate", str(plan), "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode in (0, 1), r.stderr[-800:]
    assert "the cloth is NOT the calibrated one" in r.stdout
    doc = json.loads((tmp_path / "simulation.json").read_text())
    assert doc["cloth_calibrated"] is False and doc["fps"] == 6 and doc["time_scale"] == 40.0
    cloth = doc["plies"]["P22"]["cloth"]
    assert cloth["steps_per_frame"] == 67
    assert 80.0 <= cloth["mean_edge_mm"] <= 150.0, cloth
    assert doc["timings_s"]["render_workers"] == 1 and out.stat().st_size > 0
    # the continuous check ran in the parent, on the scene's own plies and frames (the child's layout)
    from plyteam.core.checks.clearance import verdicts
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.core.motion.layout import load_layout

    opts = SimOptions(quick=True).effective()
    here = verdicts.plan_motion(load_layout(plan, opts.max_plies, opts.ply_resolution_mm), opts)
    assert doc["timings_s"]["continuous_check_in"] == "parent"
    assert doc["continuous"] == json.loads(json.dumps(here.to_json())) and here.evaluations > 0


def test_quick_probes_opengl_beside_the_build_and_only_quick_does():
    """The OpenGL probe (a Blender start of its own) runs in a thread while the scene builds; leaving the
    block waits for it, so its answer is cached for the render and no probe process outlives the run."""
    import threading

    from plyteam.core.model.sim_options import SimOptions
    from plyteam.plyteam_addon.render import video
    from plyteam.plyteam_addon.sim.pipeline import probe_beside

    video.opengl_available.cache_clear()
    with probe_beside(SimOptions(few_plies=True), "v.avi"):
        assert not any(t.name == "opengl-probe" for t in threading.enumerate())
    assert video.opengl_available.cache_info().currsize == 0  # the calibrated paths probe at the render
    with probe_beside(SimOptions(quick=True), None):
        pass
    assert video.opengl_available.cache_info().currsize == 0  # no video, no probe
    with probe_beside(SimOptions(quick=True), "v.avi") as probed:
        assert any(t.name == "opengl-probe" for t in threading.enumerate())
        probed()
        assert video.opengl_available.cache_info().currsize == 1
    assert not any(t.name == "opengl-probe" for t in threading.enumerate())
    video.opengl_available.cache_clear()
