"""The batched pieces of the robots' motion (rig keys over a whole gap or run in one numpy call) give what
the one-key-at-a-time formulas give: hand-worked values, and the scalar definitions they replace in the
hot loop (``np.cross``, :meth:`core.robot.ptp.Timed.s`, :func:`core.motion.kinematics.fk`) to the bit."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.geometry.vectors import cross3
from plyteam.core.motion.kinematics import ArmGeometry, fk, fk_many
from plyteam.core.motion.layout import load_layout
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


def _frames(rng, k: int) -> np.ndarray:
    out = np.zeros((k, 4, 4))
    for i in range(k):
        r, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        out[i, :3, :3] = r * np.sign(np.linalg.det(r))
        out[i, :3, 3] = rng.normal(size=3) * rng.uniform(0.01, 10.0)
        out[i, 3, 3] = 1.0
    return out


def test_blend_many_by_hand_and_equal_to_blend():
    from plyteam.core.motion.timeline import _blend, _blend_many

    # a quarter turn about X, halfway: the normal (0, 0, 1) -> (0, 1, 0) blends to (0, 1, 1)/sqrt 2, the
    # length direction stays X, the third axis n × x = (0, 1, -1)/sqrt 2
    a, b = np.eye(4), np.eye(4)
    b[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    b[:3, 3] = [2.0, 4.0, 6.0]
    half = _blend_many(np.array([a]), np.array([b]), np.array([0.5]))[0]
    r = math.sqrt(0.5)
    assert half[:3, 2] == pytest.approx([0.0, r, r], abs=1e-15)
    assert half[:3, 0] == pytest.approx([1.0, 0.0, 0.0], abs=1e-15)
    assert half[:3, 1] == pytest.approx([0.0, r, -r], abs=1e-15)
    assert half[:3, 3] == pytest.approx([1.0, 2.0, 3.0], abs=1e-15)
    assert half[3].tolist() == [0.0, 0.0, 0.0, 1.0]
    rng = np.random.default_rng(11)
    fa, fb = _frames(rng, 3000), _frames(rng, 3000)
    u = np.concatenate([[0.0, 1.0, 0.5], rng.uniform(0.0, 1.0, 2997)])
    got = _blend_many(fa, fb, u)
    assert all(np.array_equal(got[i], _blend(fa[i], fb[i], float(u[i]))) for i in range(len(u)))


def test_quaternions_by_hand_and_equal_to_quaternion():
    from plyteam.core.motion.rig import _hemisphere, quaternion, quaternions

    # identity, half turns about X, Y, Z (each of Shepperd's four branches) and a quarter turn about Z
    c = math.sqrt(0.5)
    rots = np.array(
        [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
        + [np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])]
    )
    want = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [c, 0, 0, c]]
    assert quaternions(rots) == pytest.approx(np.array(want, float), abs=1e-15)
    rng = np.random.default_rng(12)
    r = _frames(rng, 4000)[:, :3, :3]
    got = quaternions(r)
    assert all(np.array_equal(got[i], quaternion(r[i])) for i in range(len(r)))
    # the hemisphere: the second and third rows face away from the one before them, and are negated
    kept = _hemisphere(np.array([[1.0, 0, 0, 0], [-0.6, 0.8, 0, 0], [0.6, -0.8, 0, 0], [0, 0, 1, 0]]))
    assert kept.tolist() == [[1.0, 0, 0, 0], [0.6, -0.8, 0, 0], [0.6, -0.8, 0, 0], [0, 0, 1, 0]]


def test_joints_along_equal_to_solving_key_after_key():
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.core.motion import reach
    from plyteam.core.motion.timeline import CARRY_SAMPLES, _sampled, robot_waypoints
    from plyteam.core.robot.kinematics import PoseRefused, solutions, solve

    layout = load_layout(PLAN, cloth=False)
    wps = robot_waypoints(layout, SimOptions().settle_s, 0.04)
    checked = 0
    for robot in layout.robots:
        ws = wps[robot.id]
        start = next(i for i, w in enumerate(ws) if w.label == "clear") - 1
        end = next(i for i in range(start, len(ws)) if ws[i].label == "over")
        path = _sampled(ws[start : end + 1], CARRY_SAMPLES)
        got = reach.joints_along(robot, path)
        # the definition: the first start (bar as is, then turned; nearest START_DEG) that solve keeps
        want = None
        for turned in (False, True):
            poses = [reach._local_mm(robot, c, contacts, turned) for c, contacts in path]
            ref = np.array(reach.arm_model.START_DEG)
            for s in sorted(solutions(robot.model, poses[0]), key=lambda s: float(np.abs(s.q - ref).max())):
                try:
                    qs = [s.q]
                    for pose in poses[1:]:
                        qs.append(solve(robot.model, pose, qs[-1], keep_config=True).q)
                except PoseRefused:
                    continue
                want = np.array(qs)
                break
            if want is not None:
                break
        assert want is not None and len(path) > 40
        assert np.allclose(got[:, :6], want, rtol=0, atol=1e-9)  # degrees: to rounding (AVX-512 trig)
        assert np.array_equal(got[:, 6], [1000.0 * c for c, _ in path])
        checked += 1
    assert checked == 2


def test_key_table_is_rig_keys_as_columns_and_the_trajectory_keeps_the_last_key_a_frame():
    """:func:`core.motion.rig.key_table` (what the trajectory reads) against the keys the Blender rig
    writes (:func:`core.motion.rig.rig_keys`, a :class:`RigKey` a frame), both robots of the handshake
    plan at the export's 0.1 s keys and the simulation's: every row to the bit, in the same order; and
    the trajectory as ``keyframe_insert`` leaves the F-curves, a later key at the same frame replacing
    an earlier one (written out key by key here)."""
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.core.motion.rig import key_table, rig_keys
    from plyteam.core.motion.timeline import robot_waypoints
    from plyteam.core.motion.trajectory import Trajectory, geometry_of

    layout = load_layout(PLAN, cloth=False)
    opts = SimOptions()
    replaced = 0
    for fps, scale in ((10.0, 1.0), (float(opts.fps), opts.time_scale)):
        spf = scale / fps
        wps = robot_waypoints(layout, opts.settle_s, spf)
        for robot in layout.robots:
            ids = [g.id for g in robot.grippers]
            geom = geometry_of(robot)

            def frame_of(t: float, spf: float = spf) -> int:
                return 1 + int(round(t / spf))

            keys = rig_keys(robot, geom, wps[robot.id], frame_of)
            table = key_table(robot, geom, wps[robot.id], frame_of)
            assert len(keys) > 30 and len(table.frames) == len(keys)
            assert table.frames.tolist() == [k.frame for k in keys]
            assert np.array_equal(table.carriage, [k.carriage_m for k in keys])
            assert np.array_equal(table.q, [k.q for k in keys])
            assert np.array_equal(table.loc, [[k.grippers[g][0] for g in ids] for k in keys])
            assert np.array_equal(table.quat, [[k.grippers[g][1] for g in ids] for k in keys])
            assert np.array_equal(table.spread, [k.spread_m for k in keys])
            assert np.array_equal(table.bend, [[k.bend[g] for g in ids] for k in keys])
            assert table.labels == tuple(k.label for k in keys)
            last: dict[int, int] = {}
            for i, k in enumerate(keys):
                last[k.frame] = i
            kept = [keys[i] for _, i in sorted(last.items())]
            replaced += len(keys) - len(kept)
            tr = Trajectory.of(robot, wps[robot.id], fps, scale)
            assert np.array_equal(tr.times, [(k.frame - 1) * spf for k in kept])
            assert np.array_equal(tr.q, [k.q for k in kept])
            assert np.array_equal(tr.carriage, [k.carriage_m for k in kept])
            assert np.array_equal(tr.quat, [[k.grippers[g][1] for g in ids] for k in kept])
            assert tr.labels == tuple(k.label for k in kept)
    assert replaced > 0  # the plan has keys at a keyed frame: the replacement is exercised
