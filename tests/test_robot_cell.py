"""A cell whose robots name their real model (tests/data/kr210_cell: two KUKA KR 210 R2700-2): the
analysis refuses a drop no configuration within the joint ranges reaches, naming the joint and its
limit; a pick lasts the hand-computed trapezoids of its dominant axes; the rig reaches every waypoint
of a plan in that cell with every joint in range."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.analysis import arm_model
from plyteam.core.analysis.analyze import FeasibilityError, analyze
from plyteam.core.analysis.durations import build_instance
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook
from plyteam.core.robot.kinematics import fk

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "kr210_cell"
SAMPLE_CELL = ROOT / "samples" / "semicylinder" / "cell.json"


def test_a_drop_below_a2s_range_is_refused_with_the_joint_named():
    book = load_plybook(DATA / "refused.json")
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(DATA / "cell.json"))
    text = str(err.value)
    assert "\n" not in text
    assert "ply LOW" in text
    assert "R2 cannot lay it with R2.G1: A2 would need 10° (limit -5°)" in text
    # the same cell without models (the sample's arm) lays it: the refusal is the real arm's
    same = analyze(book, load_cell(SAMPLE_CELL))
    assert [o.robots for o in same.ply("LOW").gripper_options]


def _axis_time(delta: float, v: float, a: float) -> float:
    """The trapezoid (or triangle) of one axis from rest to rest, worked out from v and a alone."""
    d = abs(delta)
    t_ramp = v / a  # time to full speed
    if d >= v * t_ramp:  # two ramps cover v·t_ramp: there is a cruise
        return t_ramp + (d - v * t_ramp) / v + t_ramp
    return 2.0 * math.sqrt(d / a)


def test_a_pick_lasts_the_trapezoids_of_its_dominant_axes():
    cell = load_cell(DATA / "cell.json")
    an = analyze(load_plybook(DATA / "plybook.json"), cell)
    inst = build_instance(an)
    k1 = an.ply("K1").gripper_options[0]
    assert k1.robots == ("R1",)
    robot = cell.robot("R1")
    model = robot.model
    t0 = robot.table_axis_mm
    grip = k1.grips[0]
    turned, _ = arm_model.turns(robot, k1.axis_mm[0], list(k1.grips), list(k1.drops), False)
    pads = {
        "home": arm_model.base_frame(robot, t0) @ arm_model.home_pose(),
        "approach": arm_model.flange_of(robot, {grip["gripper"]: arm_model.pad_frame(grip, 250.0)}, turned),
        "grip": arm_model.flange_of(robot, {grip["gripper"]: arm_model.pad_frame(grip)}, turned),
        "lift": arm_model.flange_of(
            robot, {grip["gripper"]: arm_model.pad_frame(grip, 350.0, vertical=True)}, turned
        ),
    }
    q, prev = {}, None
    for name, flange in pads.items():
        q[name] = arm_model.joints(robot, t0, flange, prev).q
        prev = q[name]
        # the joints put the flange there (forward kinematics, independent of the solver)
        local = np.linalg.inv(arm_model.base_frame(robot, t0)) @ flange
        assert np.allclose(fk(model, q[name]), local, atol=1e-6)
    legs = []
    for a, b in (("home", "approach"), ("approach", "grip"), ("grip", "lift")):
        times = [
            _axis_time(float(q[b][k] - q[a][k]), j.speed_deg_s, j.accel_deg_s2)
            for k, j in enumerate(model.joints)
        ]
        legs.append(max(times))  # E1 stays at the table: the slowest joint sets the leg
    vacuum = cell.timing.vacuum_s
    expected = legs[0] + legs[1] + vacuum + legs[2]
    option = next(o for o in inst.options[inst.plies.index("K1")] if o.index == k1.index)
    assert option.pick_s == pytest.approx(expected, abs=1e-5)
    # not the cell's fixed timing (approach + vacuum + lift = 5.5 s)
    t = cell.timing
    assert abs(option.pick_s - (t.approach_s + t.vacuum_s + t.lift_s)) > 0.1


def _rig_run(tmp_path: Path):
    from plyteam.core.motion import rig as rigs
    from plyteam.core.motion.kinematics import ArmGeometry, kuka_of_rig
    from plyteam.core.motion.kinematics import fk as rig_fk
    from plyteam.core.motion.layout import load_layout
    from plyteam.core.motion.timeline import robot_waypoints
    from plyteam.core.planning.run import plan_plybook

    out = tmp_path / "kr210.plan.json"
    plan_plybook(DATA / "plybook.json", approach="traditional", out=out)
    layout = load_layout(out)
    waypoints = robot_waypoints(layout, 1.0, 1 / 24)
    runs = {}
    for robot in layout.robots:
        geom = ArmGeometry.of_model(robot.model)
        poses = rigs.rig_poses(robot, geom, rigs.carry_keys(waypoints[robot.id], lambda t: 1 + round(t * 24)))
        errors = [
            # where the joints put the flange against where the waypoint wants it (mm)
            1000 * float(np.linalg.norm(rig_fk(geom, p.q)[:3, 3] - (np.linalg.inv(p.base) @ p.flange)[:3, 3]))
            for p in poses
        ]
        runs[robot.id] = (robot.model, np.array([kuka_of_rig(p.q) for p in poses]), errors)
    return runs


@pytest.mark.bpy
def test_the_rig_reaches_every_waypoint_within_the_joint_ranges(tmp_path):
    runs = _rig_run(tmp_path)
    for rid, (model, q, errors) in runs.items():
        assert len(q) > 100, rid
        assert max(errors) < 0.1, rid
        lo = np.array([j.min_deg for j in model.joints])
        hi = np.array([j.max_deg for j in model.joints])
        assert np.all(q >= lo - 1e-6) and np.all(q <= hi + 1e-6), rid
    # R1 (two grippers on its bar) moves every joint less than half a turn from waypoint to waypoint
    _model, q1, _e = runs["R1"]
    assert np.abs(np.diff(q1, axis=0)).max() <= 180.0


@pytest.mark.bpy
def test_r2_never_jumps_more_than_half_a_turn(tmp_path):
    _model, q2, _e = _rig_run(tmp_path)["R2"]
    assert np.abs(np.diff(q2, axis=0)).max() <= 180.0
