"""The batched pieces of the robots' motion (rig keys over a whole gap or run in one numpy call) give what
the one-key-at-a-time formulas give: hand-worked values, and the scalar definitions they replace in the
hot loop (``np.cross``, :meth:`core.robot.ptp.Timed.s`, :func:`core.motion.kinematics.fk`) to the bit."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.motion.kinematics import ArmGeometry, fk, fk_many
from plyteam.core.motion.layout import cross3, load_layout
from plyteam.core.motion.rig import shares
from plyteam.core.robot import ptp

PLAN = Path(__file__).resolve().parent / "data" / "kr210_cell" / "table_handshake.plan.json"


def test_cross3_is_np_cross_to_the_bit():
    rng = np.random.default_rng(3)
    for _ in range(2000):
        a, b = rng.normal(size=3) * rng.uniform(0.0, 100.0), rng.normal(size=3)
        assert np.array_equal(cross3(a, b), np.cross(a, b))
    assert cross3(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])).tolist() == [0.0, 0.0, 1.0]


def test_shares_by_hand_and_equal_to_timed_s():
    # ramp 1/4 (peak rate 4/3): s(1/4) = 1/6, s(1/2) = 1/2, s(7/8) = 1 - 0.5 * 4/3 * (1/8)^2 * 4
    got = shares(ptp.Timed(0.25), np.array([-1.0, 0.0, 0.25, 0.5, 0.875, 1.0, 2.0]))
    want = [0.0, 0.0, 1 / 6, 0.5, 1 - 0.5 * (4 / 3) * 0.125**2 / 0.25, 1.0, 1.0]
    assert got == pytest.approx(want, abs=1e-15)
    for ramp in (0.5, 1 / 3, 0.25, 0.01):
        tau = np.concatenate([np.linspace(-0.1, 1.1, 2001), np.arange(1, 977) / 977])
        scalar = np.array([ptp.Timed(ramp).s(float(t)) for t in tau])
        assert np.array_equal(shares(ptp.Timed(ramp), tau), scalar), ramp


def test_base_matrices_by_hand():
    robot = load_layout(PLAN, cloth=False).robots[0]
    robot = dataclasses.replace(
        robot,
        facing=np.array([0.0, 2.0, 0.0]),  # not unit: normalised
        axis_origin=np.array([1.0, 2.0, 0.5]),
        axis_dir=np.array([1.0, 0.0, 0.0]),
        base_height_m=0.25,
    )
    ms = robot.base_matrices(np.array([0.0, 1.5]))
    # X = facing (0, 1, 0), Y = Z × X = (-1, 0, 0), Z up; A1 at origin + 1.5 m along X, 0.25 m up
    want = np.array([[0.0, -1.0, 0.0, 2.5], [1.0, 0.0, 0.0, 2.0], [0.0, 0.0, 1.0, 0.75], [0, 0, 0, 1]])
    assert ms.shape == (2, 4, 4)
    assert ms[1] == pytest.approx(want, abs=1e-15)
    assert np.array_equal(robot.base_matrix(1.5), ms[1])


def test_fk_many_by_hand_and_equal_to_fk():
    g = ArmGeometry(a1=0.35, d1=0.675, l2=1.15, l3=1.2, d6=0.215, a3=0.041)
    zero, turned = fk_many(g, np.array([[0.0] * 6, [math.pi / 2, 0, 0, 0, 0, 0]]))
    # zero pose: the flange at (a1 + l3 + d6, 0, d1 + l2 + a3), facing +X; A1 a quarter turn: along +Y
    reach = 0.35 + 1.2 + 0.215
    assert zero[:3, 3] == pytest.approx([reach, 0.0, 0.675 + 1.15 + 0.041], abs=1e-12)
    assert zero[:3, :3] == pytest.approx(np.eye(3), abs=1e-15)
    assert turned[:3, 3] == pytest.approx([0.0, reach, 0.675 + 1.15 + 0.041], abs=1e-12)
    assert turned[:3, 0] == pytest.approx([0.0, 1.0, 0.0], abs=1e-15)
    rng = np.random.default_rng(5)
    q = rng.uniform(-4.0, 4.0, (300, 6))
    assert np.max(np.abs(fk_many(g, q) - np.array([fk(g, v) for v in q]))) <= 1e-12
