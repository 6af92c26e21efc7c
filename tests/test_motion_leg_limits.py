"""A real arm's rig keys stay within its model's joint and E1 limits on every point-to-point leg.

A hand-made one-ply plan on the KR 210 cell (R1 picks K1, places it, returns; the action lengths are
the planner's durations of that option). The check is independent of the code under test: per leg
(park -> approach, approach -> grip, vacuum -> lift, over -> drop, release -> retreat, retreat ->
home) the keys' finite differences give each axis's speed per key interval and, from rest to rest,
the velocity change at every key over the shorter of its two intervals (the sound bound that
``core.execution.program.limit_verdicts`` applies); both must stay within the model's speed and
acceleration. Before the timeline took the legs from the model's PTP times, the vacuum -> lift leg
of this plan needed 1.85 x A2's acceleration and the return stopped at a tuck on its way home.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from kr210_poses import one_ply_plan
from plyteam.core.motion.kinematics import kuka_of_rig
from plyteam.core.motion.layout import load_layout
from plyteam.core.motion.timeline import robot_waypoints
from plyteam.core.motion.trajectory import Trajectory

KEY_S = 0.1  # the export's key interval
LEGS = {
    ("park", "approach"),
    ("approach", "grip"),
    ("vacuum", "lift"),
    ("over", "drop"),
    ("release", "retreat"),
    ("retreat", "home"),
}


def _plan(tmp_path: Path) -> Path:
    return one_ply_plan(tmp_path / "one.plan.json", "kr210-one-ply", 4.743664, 17.294864, 23.251739)


def test_every_ptp_leg_within_the_models_speeds_and_accelerations(tmp_path):
    layout = load_layout(_plan(tmp_path), cloth=False)
    robot = layout.robot("R1")
    wps = robot_waypoints(layout, 1.0, KEY_S)["R1"]
    traj = Trajectory.of(robot, wps, 1.0 / KEY_S, 1.0)
    axes = np.column_stack([kuka_of_rig(traj.q), 1000.0 * traj.carriage])  # deg, mm
    speed = np.array([j.speed_deg_s for j in robot.model.joints] + [robot.track.speed_mm_s])
    accel = np.array([j.accel_deg_s2 for j in robot.model.joints] + [robot.track.accel_mm_s2])
    checked = set()
    for a, b in zip(wps, wps[1:], strict=False):
        if (a.label, b.label) not in LEGS or b.t - a.t < 1e-9:
            continue
        keys = (traj.times >= a.t - 1e-6) & (traj.times <= b.t + 1e-6)
        t, q = traj.times[keys], axes[keys]
        assert len(t) >= 3, (a.label, b.label)
        dt = np.diff(t)
        v = np.diff(q, axis=0) / dt[:, None]
        assert (np.abs(v) <= speed * (1 + 1e-9)).all(), (a.label, b.label, np.abs(v).max(axis=0) / speed)
        vv = np.vstack([np.zeros(7), v, np.zeros(7)])  # from rest, to rest
        window = np.minimum(np.concatenate([[np.inf], dt]), np.concatenate([dt, [np.inf]]))
        need = np.abs(np.diff(vv, axis=0)) / window[:, None]
        assert (need <= accel * (1 + 1e-9)).all(), (a.label, b.label, need.max(axis=0) / accel)
        checked.add((a.label, b.label))
    assert checked == LEGS  # every leg was found (and the return goes home without a tuck stop)
