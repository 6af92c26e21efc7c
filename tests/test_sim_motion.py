"""Robot motion around the shared pick table: a spatially fine plan simulates without robot collisions.

The plan hands the table from one robot to the other the instant the first pick ends (what the
planners do). Before the robots waited parked and the lifted ply left the table at once, the waiting
robot drifted over the table during the other's pick and the two grippers met (reported as R1 / R2).
"""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="plyteam-bur-"))

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

from plyteam.plyteam_addon import pipeline  # noqa: E402
from plyteam.plyteam_addon.layout import load_layout  # noqa: E402
from plyteam.plyteam_addon.rigs import beam_side_faces_other, flange_and_grippers  # noqa: E402
from plyteam.plyteam_addon.timeline import Waypoint, robot_waypoints  # noqa: E402
from sim_plans import make_plan  # noqa: E402

pytestmark = pytest.mark.bpy


def test_table_handover_of_a_parallel_plan_has_no_robot_collision(tmp_path):
    make_plan(tmp_path / "plan.json", ["P03", "P02"], ["R1", "R2"], parallel=True)
    layout = load_layout(tmp_path / "plan.json")
    picks = {a["robots"][0]: a for a in layout.plan["actions"] if a["kind"] == "pick"}
    assert picks["R2"]["start_s"] == picks["R1"]["end_s"]  # the table is handed over without a gap
    # the waiting robot is parked (home pose) until its own pick starts
    wps = robot_waypoints(layout)["R2"]
    park = [w for w in wps if w.t <= picks["R2"]["start_s"]]
    assert park and all(not w.contacts for w in park)
    info = pipeline.build_scene(tmp_path / "plan.json", pipeline.SimOptions(quick=True, check_every=1))
    pipeline.bake(info)
    report = pipeline.run_checks(info)
    assert report["collisions"] == [], report["collisions"]


def test_a_single_gripper_keeps_the_idle_grippers_on_its_own_side(tmp_path):
    make_plan(tmp_path / "plan.json", ["P07"], ["R1"], pair=False)
    robot = load_layout(tmp_path / "plan.json").robot("R1")
    base = robot.base_matrix(robot.table_axis_m)
    for sign in (1.0, -1.0):  # pad along +X or -X: the next slot on the beam is on +Y or -Y
        contact = np.eye(4)
        contact[:3, 0], contact[:3, 1] = (sign, 0, 0), (0, sign, 0)
        contact[:3, 3] = (-1.5, 0.0, 0.9)
        wp = Waypoint(0.0, robot.table_axis_m, {"R1.G1": contact}, {"R1.G1": 0.0})
        turned = beam_side_faces_other(robot, wp)
        assert turned == (sign > 0)
        flange, local = flange_and_grippers(robot, wp, base, turned)
        # the gripper is exactly on its grip frame, and the rest of the beam is on R1's side (-Y)
        assert np.allclose(flange @ local["R1.G1"], contact)
        assert flange[1, 3] < -0.2
