"""A real arm's Cartesian carry (lift -> clear -> over the tool -> hover) stays within its model's joint
and E1 limits when the place lasts what the planner's durations give it.

A hand-made one-ply plan on the KR 210 cell (R1 carries K1 from the table to the mould, 2.3 m along
its rail); its action lengths are the option's durations as the planner computes them
(``timeline.carried_motions``, what ``core.analysis.durations`` sums). The check is independent of the
code under test: the export's keys (every 0.1 s) from the place's start to the hover, their finite
differences per key interval against each axis's speed, and the velocity change at every key over
the shorter of its two intervals (rest at both ends) against its acceleration, the bound
``core.execution.program.limit_verdicts`` applies. Before the carry was timed by its joints (the
transport leg was the PTP lift -> over), this plan's carry needed 4.9 x A2's acceleration at the top
corner and 1.25 x E1's on its ramps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from kr210_poses import DROP, GRIP, one_ply_plan
from plyteam.core.inputs.cell import load_cell
from plyteam.core.motion.kinematics import kuka_of_rig
from plyteam.core.motion.layout import load_layout, robot_layout
from plyteam.core.motion.timeline import carried_motions, robot_waypoints
from plyteam.core.motion.trajectory import Trajectory

DATA = Path(__file__).parent / "data" / "kr210_cell"
KEY_S = 0.1  # the export's key interval
DRAPE_S = 6.0


def _plan(tmp_path: Path) -> Path:
    cell = load_cell(DATA / "cell.json")
    r1 = cell.robot("R1")
    m = carried_motions([robot_layout(r1)], [GRIP], [DROP], {"R1": 2800.0})["R1"]
    pick = m.approach_s + cell.timing.vacuum_s + m.lift_s
    place = m.transport_s + DRAPE_S
    ret = m.back_s
    return one_ply_plan(tmp_path / "one.plan.json", "kr210-one-carry", pick, pick + place, pick + place + ret)


def test_carry_keys_within_the_models_speeds_and_accelerations(tmp_path):
    layout = load_layout(_plan(tmp_path), cloth=False)
    robot = layout.robot("R1")
    wps = robot_waypoints(layout, 1.0, KEY_S)["R1"]
    start = next(w for w in wps if w.label == "transport")
    over = next(w for w in wps if w.label == "over")
    assert over.t - start.t > 3.0  # the carry is there, and long enough to be keyed densely
    traj = Trajectory.of(robot, wps, 1.0 / KEY_S, 1.0)
    axes = np.column_stack([kuka_of_rig(traj.q), 1000.0 * traj.carriage])  # deg, mm
    speed = np.array([j.speed_deg_s for j in robot.model.joints] + [robot.track.speed_mm_s])
    accel = np.array([j.accel_deg_s2 for j in robot.model.joints] + [robot.track.accel_mm_s2])
    keys = (traj.times >= start.t - 1e-6) & (traj.times <= over.t + 1e-6)
    t, q = traj.times[keys], axes[keys]
    assert len(t) >= 30
    assert np.abs(q[-1, 6] - q[0, 6]) > 2000.0  # E1 travels the rail during the carry
    dt = np.diff(t)
    v = np.diff(q, axis=0) / dt[:, None]
    assert (np.abs(v) <= speed * (1 + 1e-9)).all(), np.abs(v).max(axis=0) / speed
    vv = np.vstack([np.zeros(7), v, np.zeros(7)])  # from rest (the lift), to rest (the hover)
    window = np.minimum(np.concatenate([[np.inf], dt]), np.concatenate([dt, [np.inf]]))
    need = np.abs(np.diff(vv, axis=0)) / window[:, None]
    assert (need <= accel * (1 + 1e-9)).all(), need.max(axis=0) / accel
