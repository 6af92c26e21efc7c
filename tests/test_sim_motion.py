"""Robot motion around the shared pick table: a spatially fine plan simulates without robot collisions.

The plan hands the table from one robot to the other the instant the first pick ends (what the
planners do). Before the robots waited parked and the lifted ply left the table at once, the waiting
robot drifted over the table during the other's pick and the two grippers met (reported as R1 / R2).
"""

from __future__ import annotations

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

from plyteam.core.model.sim_options import SimOptions  # noqa: E402
from plyteam.core.motion.kinematics import ArmGeometry  # noqa: E402
from plyteam.core.motion.layout import load_layout  # noqa: E402
from plyteam.core.motion.rig import STACK_M, beam_side_faces_other, flange_and_grippers, turn_beam  # noqa: E402
from plyteam.core.motion.timeline import Waypoint, robot_waypoints, wrap_roll  # noqa: E402
from plyteam.plyteam_addon.sim import pipeline  # noqa: E402
from plyteam.plyteam_addon.sim.motion_check import motion_check  # noqa: E402
from sim_plans import make_plan  # noqa: E402

pytestmark = pytest.mark.bpy


def test_table_handover_of_a_parallel_plan_has_no_robot_collision(tmp_path):
    """Checked by the motion check (robots only, every frame and 3 sub-frames between), not by a cloth
    bake: robot collisions are tested on the robot parts alone (plyteam_addon.sim.motion_check), the
    rigs and timeline are the full simulation's, and its samples are a superset of the full simulation's
    ``check_every=1`` frames, so a collision the bake would report is found here too. Without the parked
    wait (the ``park`` waypoint of timeline._pick removed) R2 drifts over the table and this fails."""
    make_plan(tmp_path / "plan.json", ["P03", "P02"], ["R1", "R2"], parallel=True)
    layout = load_layout(tmp_path / "plan.json")
    picks = {a["robots"][0]: a for a in layout.document.to_json()["actions"] if a["kind"] == "pick"}
    assert picks["R2"]["start_s"] == picks["R1"]["end_s"]  # the table is handed over without a gap
    # the waiting robot is parked (home pose) until its own pick starts
    wps = robot_waypoints(layout)["R2"]
    park = [w for w in wps if w.t <= picks["R2"]["start_s"]]
    assert park and all(not w.contacts for w in park)
    report = motion_check(tmp_path / "plan.json", SimOptions(few_plies=True))
    assert report.substeps == 4 and report.samples > 4 * 40  # > 40 frames: the whole plan is sampled
    assert report.collisions == (), report.collisions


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


def _cylinder_drop(angle_deg: float, x: float = 1.5, r: float = 1.0, z0: float = 0.8) -> np.ndarray:
    a = np.radians(angle_deg)
    m = np.eye(4)
    m[:3, 2] = (0.0, np.sin(a), np.cos(a))  # normal
    m[:3, 0] = (-1.0, 0.0, 0.0)  # pad along the mould's axis
    m[:3, 1] = np.cross(m[:3, 2], m[:3, 0])
    m[:3, 3] = (x, r * np.sin(a), z0 + r * np.cos(a))
    return m


def test_a_wrap_ply_is_laid_crown_first_without_being_pulled_taut():
    drops = {"R1.G1": _cylinder_drop(-63.4), "R2.G1": _cylinder_drop(63.4)}
    roll = wrap_roll(drops)
    assert roll is not None
    for g, frames in roll.items():
        assert np.allclose(frames[-1], drops[g])  # ends on the drop frame
        assert np.allclose(frames[0][:3, 2], (0, 0, 1), atol=1e-9)  # starts flat over the crown
        assert frames[0][2, 3] == pytest.approx(1.8)
        alpha = np.radians(63.4)
        for f in frames:
            # ply length from the crown to the gripper: arc on the mould + straight tangent, never more
            # than the flat pattern's (fibre does not stretch), and the gripper stays outside the mould
            phi = np.arctan2(abs(f[1, 2]), f[2, 2])
            tangency = np.array([np.sign(f[1, 3]) * np.sin(phi), 0.8 + np.cos(phi)])
            length = phi + np.linalg.norm(f[1:3, 3] - tangency)
            assert length <= alpha + 1e-9
            assert np.hypot(f[1, 3], f[2, 3] - 0.8) >= 1.0 - 1e-9
    # middle first: flat over the crown the grippers are almost the flat distance apart
    gap = np.linalg.norm(roll["R1.G1"][0][:3, 3] - roll["R2.G1"][0][:3, 3])
    assert 0.95 * 2 * alpha < gap < 2 * alpha
    # drops side by side on the crown are no wrap: lowered straight as before
    assert wrap_roll({"a": _cylinder_drop(5), "b": _cylinder_drop(-5, x=2.5)}) is None


def test_a_wrap_strip_drapes_close_to_its_target(tmp_path):
    # P06 wraps 2.2 m around the mould; its two grips sit 76 degrees apart on the flanks. Lowered at both
    # ends at once it settled 134 mm RMS off (measured); crown first it lies within a few centimetres
    # (56 mm with the old sample table that reached 300 mm under the mould's end, 64 mm with the table
    # clear of it at x -3400..0, picked 200 mm farther away: issue 10's table/tool clash check).
    make_plan(tmp_path / "plan.json", ["P06"], ["R1"])
    info = pipeline.build_scene(tmp_path / "plan.json", SimOptions(few_plies=True))
    pipeline.bake(info)
    p = pipeline.run_checks(info).to_json()["plies"]["P06"]
    assert p["deviation_rms_mm"] < 70 and p["breakaway"] is False


def test_a_lone_pad_low_on_the_near_flank_turns_its_bar_up_the_slope_in_the_air(tmp_path):
    make_plan(tmp_path / "plan.json", ["P07"], ["R1"], pair=False)
    robot = load_layout(tmp_path / "plan.json").robot("R1")
    geom = ArmGeometry.for_reach(robot.reach_m, STACK_M)
    c = robot.table_axis_m
    base = robot.base_matrix(c)
    f, up = robot.facing, np.array([0.0, 0.0, 1.0])
    # a flank 65° steep facing R1, 1.16 m out from its base, 0.13 m above it (the half cone's S036)
    drop = np.eye(4)
    drop[:3, 2] = -0.906 * f + 0.423 * up
    drop[:3, 2] /= np.linalg.norm(drop[:3, 2])
    drop[:3, 0] = robot.axis_dir
    drop[:3, 1] = np.cross(drop[:3, 2], drop[:3, 0])
    drop[:3, 3] = base[:3, 3] + 1.155 * f + 0.131 * up
    table = np.eye(4)
    table[:3, 0], table[:3, 1] = drop[:3, 0], np.cross(up, drop[:3, 0])
    table[:3, 3] = (-1.5, 0.0, 0.9)
    g = "R1.G1"
    span = [
        Waypoint(0.0, c, {g: table}, {g: 0.0}, "grip"),
        Waypoint(1.0, c, {g: table}, {g: 0.0}, "clear"),
        Waypoint(2.0, c, {g: drop}, {g: 0.0}, "transport"),
        Waypoint(3.0, c, {g: drop}, {g: 0.0}, "drop"),
    ]
    first = beam_side_faces_other(robot, span[0])
    turns = turn_beam(robot, geom, span)
    # at the table as before; in the air after leaving it, and at the drop, the other way
    assert turns == [first, first, not first, not first]

    def shoulder_to_wrist(turned: bool) -> np.ndarray:
        flange, _ = flange_and_grippers(robot, span[-1], base, turned)
        wrist = flange[:3, 3] - geom.d6 * flange[:3, 0]
        return wrist - (base[:3, 3] + geom.a1 * f + geom.d1 * up)

    folded, turned = shoulder_to_wrist(first), shoulder_to_wrist(not first)
    # as first decided, the wrist sits under the shoulder (the folded arm); turned, it is not
    assert -folded[2] > np.linalg.norm(folded[:2])
    assert -turned[2] < np.linalg.norm(turned[:2])
    assert turned[2] > folded[2] + 0.4
    # a team's drop keeps the bar: turned up the flank it would meet the other robot's over the crown
    team = [*span[:-1], Waypoint(3.0, c, {g: drop}, {g: 0.0}, "drop", team=True)]
    assert turn_beam(robot, geom, team) == [first] * 4


def test_a_team_carries_its_ply_with_its_pads_at_the_flat_distance(tmp_path):
    # a team ply of the sample (P01: 3200 mm long, R1 + R2 pads at its ends): an inextensible ply between two arms is
    # taut, so their pads must keep the grips' distance on the flat pattern (the plan's uv, 3010 mm)
    # in every frame the cloth sees; eased keys had them 11 mm (+0.37 %) apart after the clear move
    import subprocess
    import sys

    from plyteam.core.motion.timeline import ply_events
    from sim_plans import SAMPLE

    plan = tmp_path / "plan.json"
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
            "parallel",
            "--out",
            str(plan),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    info = pipeline.build_scene(plan, SimOptions(robots_only=True))
    pick = next(
        a for a in info.layout.document.to_json()["actions"] if a["kind"] == "pick" and len(a["robots"]) == 2
    )
    uv = {g["gripper"]: np.asarray(g["uv_mm"], float) / 1000 for g in pick["grips"]}
    a, b = sorted(uv)
    flat = float(np.linalg.norm(uv[a] - uv[b]))
    ev = ply_events(info.layout)[pick["ply"]]
    pads = {g: bpy.data.objects[n] for r in info.rigs for g, n in r.grippers.items() if g in uv}
    scene = bpy.data.scenes[info.scene]
    strain = []
    for f in range(info.frame_of(ev.lift), info.frame_of(ev.over) + 1):
        scene.frame_set(f)
        p = {g: np.array(o.matrix_world)[:3, 3] for g, o in pads.items()}
        strain.append(float(np.linalg.norm(p[a] - p[b])) / flat - 1.0)
    assert len(strain) >= 5 and max(abs(s) for s in strain) < 0.0005, strain


def test_the_sample_traditional_plan_moves_no_arm_into_its_own_turret_or_carriage(tmp_path):
    """The robots-only motion check of the sample's traditional plan: no robot reaches into its own
    turret, base or carriage. Before, P22 (one gripper, the bar as mounted) folded R2's elbow to 12°,
    its forearm, wrist and an idle mast through its own turret and carriage for 13 s; the bar turned
    puts the wrist 0.97 m out (rigs.ELBOW_FOLD_DEG). And P06 (a team wrap) had R1's wrist a slot's
    offset under its shoulder, missed by the analysis' pedestal rule until it took the slot offset."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from plyteam.core.planning.run import plan_plybook

    book = Path(__file__).resolve().parents[1] / "samples" / "semicylinder" / "plybook.json"
    plan_plybook(book, approach="traditional", out=tmp_path / "plan.json")
    r = subprocess.run(
        [sys.executable, "-m", "plyteam.plyteam_addon.sim.batch", str(tmp_path / "plan.json"), "--robots-only",
         "--substeps", "1"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    report = json.loads(r.stdout.strip().splitlines()[-1])
    assert report["samples"] > 900  # the whole 766 s plan, every frame
    assert report["self_contacts"] == [], report["self_contacts"]
    assert report["collisions"] == [], report["collisions"]
