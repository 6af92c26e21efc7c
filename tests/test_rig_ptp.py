"""The rig's keys of a robot with a real model follow a synchronised trapezoid between waypoints (issue
20 item 2): answers worked out by hand for E1 on a track of 500 mm/s, 1000 mm/s²."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.motion.layout import load_layout
from plyteam.core.motion.rig import rig_keys
from plyteam.core.motion.timeline import Waypoint
from plyteam.core.motion.trajectory import geometry_of
from plyteam.core.robot import ptp
from plyteam.core.robot.model import Track

PLAN = Path(__file__).resolve().parent / "data" / "kr210_cell" / "table_handshake.plan.json"


def test_timed_trapezoid_by_hand():
    # ramp 1/4: peak rate 4/3, s(1/4) = 0.5 * 4/3 * 1/16 * 4 = 1/6, s(1/2) = 4/3 * (1/2 - 1/8) = 1/2
    shape = ptp.Timed(0.25)
    assert shape.s(0.0) == 0.0 and shape.s(1.0) == pytest.approx(1.0)
    assert shape.s(0.25) == pytest.approx(1 / 6)
    assert shape.s(0.5) == pytest.approx(0.5)
    assert shape.s(0.875) == pytest.approx(1 - 0.5 * (4 / 3) * 0.125**2 / 0.25)


def test_fitted_takes_the_longest_ramp_the_speed_allows():
    # 1000 mm at 500 mm/s in 3 s: cruise needs 2 s, so the ramp is 1/3 (1 s up, 1 s down, 500 mm/s²)
    assert ptp.fitted([1000.0], [500.0], 3.0).ramp == pytest.approx(1 / 3)
    # plenty of time: the triangle (least acceleration)
    assert ptp.fitted([100.0], [500.0], 3.0).ramp == 0.5


def test_the_carriage_follows_the_trapezoid_between_two_waypoints():
    robot = load_layout(PLAN, cloth=False).robots[0]
    robot = dataclasses.replace(robot, track=Track(0.0, 6000.0, 500.0, 1000.0))
    wps = [Waypoint(0.0, 0.0, label="home"), Waypoint(3.0, 1.0, label="home")]
    keys = rig_keys(robot, geometry_of(robot), wps, lambda t: 1 + int(round(t / 0.1)))
    e1 = {k.frame: 1000.0 * k.carriage_m for k in keys}
    assert sorted(e1) == list(range(1, 32))  # a key every 0.1 s
    # by hand: 500 mm/s² for 1 s, 500 mm/s for 1 s, -500 mm/s² for 1 s
    assert e1[6] == pytest.approx(0.5 * 500 * 0.5**2)  # t = 0.5 s: 62.5 mm (linear keys: 166.7)
    assert e1[16] == pytest.approx(250 + 500 * 0.5)  # t = 1.5 s
    assert e1[26] == pytest.approx(1000 - 62.5)  # t = 2.5 s
    v = np.diff([e1[f] for f in sorted(e1)]) / 0.1
    assert v.max() <= 500 + 1e-9 and np.abs(np.diff(v)).max() / 0.1 <= 500 + 1e-6
    # the joints do not move (home to home): the same A1..A6 at every key
    assert np.ptp([k.q for k in keys], axis=0).max() == pytest.approx(0.0, abs=1e-12)


def test_a_cell_without_model_keys_as_before():
    robot = load_layout(PLAN, cloth=False).robots[0]
    robot = dataclasses.replace(robot, model=None, track=None)
    wps = [Waypoint(0.0, 0.0, label="home"), Waypoint(3.0, 1.0, label="home")]
    keys = rig_keys(robot, geometry_of(robot), wps, lambda t: 1 + int(round(t / 0.1)))
    assert [k.frame for k in keys] == [1, 31]
