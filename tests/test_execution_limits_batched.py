"""``program.limit_verdicts`` and ``corner_deviation`` over all blocks at once (``program.Blocks``) against
the block-by-block loop they replaced (kept here as the reference, on ``program.motion_runs``): the same
verdicts in the same order with the same values, and the same deviation to the bit, on random programs
with dwells, waits, outputs, zero-length moves (NaN speeds) and points beyond the limits."""

from __future__ import annotations

import random

import numpy as np
from plyteam.core.execution import program
from plyteam.core.execution.program import Dwell, Move, Output, Point, Program, Publish, WaitPeer
from plyteam.core.inputs.io_map import RobotIo, SignalRange
from plyteam.core.robot.catalogue import KR210_R2700_2
from plyteam.core.robot.model import Track

HOME = (0.0, -90.0, 90.0, 0.0, 45.0, 0.0, 0.0)


def _reference_verdicts(prog: Program) -> list[program.LimitVerdict]:
    speed, accel = program.limits_of(prog)
    out = []
    for t, q in program.motion_runs(prog):
        dt = np.diff(t)
        v = np.diff(q, axis=0) / dt[:, None]
        ratio = np.abs(v) / speed
        for i in np.nonzero(ratio.max(axis=1) > 1.0 + 1e-9)[0]:
            j = int(np.argmax(ratio[i]))
            out.append(
                program.LimitVerdict(
                    prog.robot, program.AXIS_NAMES[j], float(t[i]), "speed", abs(v[i, j]), speed[j]
                )
            )
        vv = np.vstack([np.zeros(7), v, np.zeros(7)])
        window = np.minimum(np.concatenate([[np.inf], dt]), np.concatenate([dt, [np.inf]]))
        need = np.abs(np.diff(vv, axis=0)) / window[:, None]
        ar = need / accel
        for i in np.nonzero(ar.max(axis=1) > 1.0 + 1e-9)[0]:
            j = int(np.argmax(ar[i]))
            out.append(
                program.LimitVerdict(
                    prog.robot, program.AXIS_NAMES[j], float(t[i]), "acceleration", need[i, j], accel[j]
                )
            )
    return sorted(out, key=lambda v: v.t)


def _reference_corner(prog: Program) -> float:
    _, accel = program.limits_of(prog)
    worst = 0.0
    for t, q in program.motion_runs(prog):
        v = np.diff(q, axis=0) / np.diff(t)[:, None]
        dv = np.diff(np.vstack([np.zeros(7), v, np.zeros(7)]), axis=0)
        worst = max(worst, float((dv**2 / (8 * accel)).max()))
    return worst


def _random_program(rng: random.Random) -> Program:
    steps, pts = [], []
    for k in range(rng.randint(0, 60)):
        kind = rng.choice("MMMMMODWP")
        if kind == "M":
            axes = tuple(rng.uniform(-200, 200) for _ in range(6)) + (rng.uniform(0, 6000),)
            if pts and rng.random() < 0.2:
                axes = pts[-1].axes  # a move that stays
            pts.append(Point(f"P{k}", axes))
            steps.append(Move(f"P{k}", rng.choice((0.0, 0.012, 0.1, 0.5, 3.0, 40.0))))
        elif kind == "O":
            steps.append(Output(1, rng.random() < 0.5, "R1.G1"))
        elif kind == "D":
            steps.append(Dwell(rng.choice((0.0, 0.5))))
        elif kind == "W":
            steps.append(WaitPeer("R2", k))
        else:
            steps.append(Publish(k))
    return Program(
        "R1",
        KR210_R2700_2,
        Track(0.0, 6000.0, 500.0, 1000.0),
        RobotIo({"R1.G1": 1}, SignalRange(101, 108), {"R2": SignalRange(201, 208)}),
        HOME,
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        tuple(pts),
        tuple(steps),
    )


def _same(a: float, b: float) -> bool:
    return (np.isnan(a) and np.isnan(b)) or a == b


def test_batched_limits_equal_the_loop_over_blocks():
    rng = random.Random(21)
    seen = 0
    for _ in range(400):
        prog = _random_program(rng)
        want, got = _reference_verdicts(prog), program.limit_verdicts(prog)
        assert [(v.axis, v.t, v.kind) for v in got] == [(v.axis, v.t, v.kind) for v in want]
        assert all(_same(g.need, w.need) and g.limit == w.limit for g, w in zip(got, want, strict=True))
        assert _same(program.corner_deviation(prog), _reference_corner(prog))
        seen += len(want)
    assert seen > 1000  # the random programs do break the limits


def test_a_move_beyond_the_speed_by_hand():
    # A1 0 -> 30 deg in 0.1 s: 300 deg/s over the KR 210's 116.8 (hand), then at rest: one speed
    # verdict at 0 s, and the corners at 0 and 0.1 s need 300 / 0.1 = 3000 deg/s² (limit 113.6)
    pts = [Point("P1", (30.0, -90.0, 90.0, 0.0, 45.0, 0.0, 0.0))]
    prog = _random_program(random.Random(0))
    prog = Program(
        prog.robot,
        prog.model,
        prog.track,
        prog.io,
        HOME,
        prog.base,
        prog.e1_dir,
        tuple(pts),
        (Move("P1", 0.1),),
    )
    v = program.limit_verdicts(prog)
    assert [(x.axis, x.t, x.kind) for x in v] == [
        ("A1", 0.0, "speed"),
        ("A1", 0.0, "acceleration"),
        ("A1", 0.1, "acceleration"),
    ]
    assert abs(v[0].need - 300.0) < 1e-9 and abs(v[1].need - 3000.0) < 1e-6
    a1 = KR210_R2700_2.joints[0].accel_deg_s2
    assert abs(program.corner_deviation(prog) - 300.0**2 / (8 * a1)) < 1e-6
