"""The shortest time of a motion along a fixed path (core/robot/pathtime.py), against hand-worked cases.

1. One axis moving linearly in the path parameter: the rest-to-rest trapezoid of ramp 1/3 peaks at
   1.5·Δ/T and accelerates at 4.5·Δ/T², so T = max(1.5·Δ/v, sqrt(4.5·Δ/a)) exactly; a motion played
   1 % quicker breaks a limit (checked by finite differences of the played motion).
2. A 2-link planar arm (l1 = l2 = 1 m) whose wrist moves along a line through the shoulder, r from
   0.5 to 1.5 m: the elbow's inner angle γ has cos γ = 1 - r²/2, so dγ/dr = 1/sqrt(1 - r²/4) and
   d²γ/dr² = (r/4)·(1 - r²/4)^(-3/2) (both largest at r = 1.5: 1.5119 rad/m and 1.2959 rad/m²); the
   shoulder turns by α = acos(r/2), half the elbow's rate. The closed form from these analytic
   maxima equals the function's result from sampled IK within 0.5 %, and the motion played at that
   time stays within both joints' limits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from plyteam.core.robot.pathtime import path_duration
from plyteam.core.robot.ptp import CARRY_PROFILE, Timed


def _played(q_of_u, shape: Timed, duration: float, steps: int = 20000):
    """Speeds and accelerations (finite differences) of the path played as u = shape.s(t/T)."""
    t = np.linspace(0.0, duration, steps + 1)
    u = np.array([shape.s(x / duration) for x in t])
    q = q_of_u(u)
    dt = t[1] - t[0]
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    return np.abs(v).max(axis=0), np.abs(a).max(axis=0)


@pytest.mark.parametrize(
    ("delta", "speed", "accel", "expected"),
    [
        (90.0, 100.0, 50.0, math.sqrt(4.5 * 90.0 / 50.0)),  # acceleration-bound: 2.846 s
        (90.0, 30.0, 1000.0, 1.5 * 90.0 / 30.0),  # speed-bound: 4.5 s
    ],
)
def test_one_axis_linear_path_is_the_trapezoid(delta, speed, accel, expected):
    u = np.linspace(0.0, 1.0, 41)
    q = (delta * u)[:, None]
    t = path_duration(q, [speed], [accel], CARRY_PROFILE)
    assert t == pytest.approx(expected, rel=1e-12)

    def line(x):
        return (delta * x)[:, None]

    v, a = _played(line, CARRY_PROFILE, t)
    assert v[0] <= speed * 1.001 and a[0] <= accel * 1.002
    v, a = _played(line, CARRY_PROFILE, 0.99 * t)
    assert v[0] > speed * 1.005 or a[0] > accel * 1.01


def _two_link(r: np.ndarray) -> np.ndarray:
    """(shoulder, elbow) in degrees of a 2-link arm (l1 = l2 = 1) reaching r along the x axis."""
    shoulder = -np.arccos(r / 2.0)  # elbow up: the upper arm below the line
    elbow = np.pi - np.arccos(1.0 - r * r / 2.0)  # the turn from the upper arm's line
    return np.degrees(np.column_stack([shoulder, elbow]))


def test_two_link_line_through_the_shoulder():
    speeds, accels = np.array([60.0, 60.0]), np.array([90.0, 90.0])
    r0, r1 = 0.5, 1.5
    # hand-worked maxima (at r = 1.5), deg per unit of u (r = r0 + u)
    d_elbow = math.degrees(1.0 / math.sqrt(1.0 - r1**2 / 4.0))
    dd_elbow = math.degrees((r1 / 4.0) * (1.0 - r1**2 / 4.0) ** -1.5)
    d1 = np.array([d_elbow / 2.0, d_elbow])
    d2 = np.array([dd_elbow / 2.0, dd_elbow])
    ramp = CARRY_PROFILE.ramp
    t_v = d1 / ((1 - ramp) * speeds)
    t_a = np.sqrt((d2 / (1 - ramp) ** 2 + d1 / (ramp * (1 - ramp))) / accels)
    expected = float(max(t_v.max(), t_a.max()))
    assert expected == pytest.approx(2.487, abs=2e-3)  # the elbow's acceleration, worked by hand

    u = np.linspace(0.0, 1.0, 801)
    got = path_duration(_two_link(r0 + u * (r1 - r0)), speeds, accels, CARRY_PROFILE)
    assert got == pytest.approx(expected, rel=5e-3)

    v, a = _played(lambda x: _two_link(r0 + x * (r1 - r0)), CARRY_PROFILE, got)
    assert (v <= speeds * 1.001).all(), v
    assert (a <= accels * 1.002).all(), a


def test_still_path_takes_no_time():
    assert path_duration(np.zeros((5, 3)), [1, 1, 1], [1, 1, 1], CARRY_PROFILE) == 0.0
