"""Synchronised PTP durations against the hand-computed trapezoid (KUKA's figures of the KR 210 R2700-2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plyteam.core.robot import ptp
from plyteam.core.robot.catalogue import KR210_R2700_2, track

M = KR210_R2700_2
V1, A1 = math.degrees(2.0384), math.degrees(1.98271)  # A1: 116.79 deg/s, 113.60 deg/s2 (v²/a = 120.1 deg)


def test_a_long_a1_move_cruises():
    q0 = np.zeros(6) + [0, -90, 90, 0, 45, 0]
    q1 = q0 + [150, 5, -5, 10, 0, 10]
    # Δ = 150 deg >= v²/a: t = Δ/v + v/a = 1.2844 + 1.0281 s
    assert ptp.duration(M, q0, q1) == pytest.approx(150 / V1 + V1 / A1, rel=1e-12)
    assert ptp.duration(M, q0, q1) == pytest.approx(2.3125, abs=1e-3)


def test_a_short_a1_move_is_a_triangle():
    q0 = np.array([0, -90, 90, 0, 45, 0.0])
    q1 = q0 + [30, 0, 0, 0, 0, 0]
    assert ptp.duration(M, q0, q1) == pytest.approx(2 * math.sqrt(30 / A1), rel=1e-12)  # 1.0278 s


def test_all_axes_start_and_stop_together_within_their_limits():
    tr = track(0, 6000, 500, 1000)
    q0 = np.array([0, -90, 90, 0, 45, 0, 1000.0])
    q1 = np.array([120, -60, 70, 200, -30, -100, 1400.0])
    move = ptp.ptp(M, q0, q1, tr)
    speeds = np.array([j.speed_deg_s for j in M.joints] + [500.0])
    accels = np.array([j.accel_deg_s2 for j in M.joints] + [1000.0])
    assert np.allclose(move.at(0.0), q0) and np.allclose(move.at(move.duration), q1)
    # every moving axis is still short of its target just before the end: they stop together
    assert np.all(np.abs(move.at(move.duration - 0.05) - q1) > 1e-6)
    ts = np.linspace(0, move.duration, 2001)
    pos = np.array([move.at(t) for t in ts])
    vel = np.diff(pos, axis=0) / np.diff(ts)[:, None]
    acc = np.diff(vel, axis=0) / np.diff(ts)[1:, None]
    assert np.all(np.abs(vel) <= speeds * (1 + 1e-9))
    assert np.all(np.abs(acc) <= accels * 1.01)
    # the slowest axis alone sets the duration: A4's 200 deg at 179 deg/s, 403.3 deg/s2
    v4, a4 = math.degrees(3.12413936106985), 7.03857 * 180 / math.pi
    slowest = max(ptp.axis_time(d, v, a) for d, v, a in zip(q1 - q0, speeds, accels, strict=True))
    assert move.duration == pytest.approx(slowest)
    assert ptp.axis_time(200, v4, a4) == pytest.approx(200 / v4 + v4 / a4)


def test_a_long_track_move_is_set_by_e1():
    tr = track(0, 6000, 500, 1000)
    q0 = np.array([0, -90, 90, 0, 45, 0, 0.0])
    q1 = q0 + [10, 0, 0, 0, 0, 0, 3000]
    assert ptp.duration(M, q0, q1, tr) == pytest.approx(3000 / 500 + 500 / 1000)  # 6.5 s
    assert ptp.sample(M, q0, q1, 3.25, tr)[6] == pytest.approx(1500)  # symmetric: half way at half time


def test_the_rig_s_straight_line_ptp_time_when_speed_and_acceleration_bind_on_different_axes():
    # A4 200 deg (speed-bound: 200/179 = 1.1173 s at cruise) and A1 120 deg (acceleration-bound:
    # 120/113.6 = 1.0563 s²): one shape s(t) for both needs T = S + A/S = 1.1173 + 1.0563/1.1173
    # = 2.0627 s (the ramp share 1 - S/T = 0.4583), longer than either axis alone (A1's triangle
    # 2·sqrt(1.0563) = 2.0556 s); the per-axis profiles of ptp.ptp would take 2.0556 s, a time the
    # rig's proportional keys cannot keep within A1's acceleration
    v4, a1 = M.joints[3].speed_deg_s, A1
    q0 = np.array([0, -90, 90, 0, 45, 0.0])
    q1 = q0 + [120, 0, 0, 200, 0, 0]
    s, a = 200 / v4, 120 / a1
    t = ptp.line_duration(M, q0, q1)
    assert t == pytest.approx(s + a / s, rel=1e-12)
    assert t == pytest.approx(2.0627, abs=1e-4)
    assert ptp.duration(M, q0, q1) == pytest.approx(2 * math.sqrt(120 / a1), rel=1e-12)
    # the rig's shape at that time keeps every axis within its speed and acceleration, A1 exactly
    shape = ptp.fitted(q1 - q0, [j.speed_deg_s for j in M.joints], t)
    r = shape.ramp
    assert r == pytest.approx(1 - s / t, rel=1e-9)
    assert 120 / (t * t * r * (1 - r)) == pytest.approx(a1, rel=1e-9)
    assert 200 / (t * (1 - r)) == pytest.approx(v4, rel=1e-9)
    # a shorter time breaks A1's acceleration at the speed-limited ramp
    r2 = ptp.fitted(q1 - q0, [j.speed_deg_s for j in M.joints], t - 0.05).ramp
    assert 120 / ((t - 0.05) ** 2 * r2 * (1 - r2)) > a1


def test_the_line_time_of_one_axis_is_its_trapezoid():
    q0 = np.array([0, -90, 90, 0, 45, 0.0])
    assert ptp.line_duration(M, q0, q0 + [150, 0, 0, 0, 0, 0]) == pytest.approx(150 / V1 + V1 / A1, rel=1e-12)
    assert ptp.line_duration(M, q0, q0 + [30, 0, 0, 0, 0, 0]) == pytest.approx(2 * math.sqrt(30 / A1))
    assert ptp.line_duration(M, q0, q0) == 0.0
