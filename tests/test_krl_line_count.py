"""``krl.src_line_count``: the line count of the main ``.src`` that ``--split auto`` compares with the
budget, without writing the text. Checked against the written text itself (``write_src``'s lines) on
programs of random step sequences (moves, triggers, dwells, waits, outputs, a warning, split or not) and
on a count worked out by hand."""

from __future__ import annotations

import dataclasses
import random

from plyteam.core.execution import krl
from plyteam.core.execution.program import Dwell, Move, Output, Part, Point, Program, Publish, WaitPeer
from plyteam.core.inputs.io_map import RobotIo, SignalRange
from plyteam.core.robot.catalogue import KR210_R2700_2
from plyteam.core.robot.model import Track

HOME = (0.0, -90.0, 90.0, 0.0, 45.0, 0.0, 0.0)


def _prog(steps, points, grippers=None, warning=None, parts=()) -> Program:
    return Program(
        "R1",
        KR210_R2700_2,
        Track(0.0, 6000.0, 500.0, 1000.0),
        RobotIo(grippers or {"R1.G1": 1}, SignalRange(101, 108), {"R2": SignalRange(201, 208)}),
        HOME,
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        tuple(points),
        tuple(steps),
        warning,
        parts,
    )


def test_count_by_hand():
    # 3 + header 1 + signals 2 + set-up 7 + one gripper 1 + 3 = 17 before the body; the body: SPLINE,
    # START, SPTP, PART, a trigger, SPTP, PART, END, ENDSPLINE (9), WAIT SEC (1), $OUT plain (1),
    # WAIT FOR (1), SPLINE, START, SPTP, PART, END, ENDSPLINE (6) = 18; 10 after: 45
    steps = [
        Move("P1", 1.0),
        Publish(1),
        Move("P2", 1.0),
        Dwell(0.5),
        Output(1, True, "R1.G1"),
        WaitPeer("R2", 1),
        Move("P3", 1.0),
    ]
    pts = [Point(f"P{k}", HOME) for k in (1, 2, 3)]
    prog = _prog(steps, pts)
    assert krl.src_line_count(prog, "hand") == 45
    assert len(krl.write_src(prog, "hand").splitlines()) == 45


def test_count_equals_the_written_lines_on_random_programs():
    rng = random.Random(21)
    # gripper names that break a line (str.splitlines breaks at \r, \x0b, \x1c, \x85, \u2028 ...) count
    grippers = {"R1.G1": 1, "R1\rG2": 2, "G\u2028X": 3, "G\r": 4}
    names = list(grippers)
    for trial in range(300):
        steps, pts = [], []
        for k in range(rng.randint(0, 40)):
            kind = rng.choice("MMMOPDWx")
            if kind == "M":
                pts.append(Point(f"P{k}", HOME))
                steps.append(Move(f"P{k}", rng.choice((0.1, 0.25, 1.0))))
            elif kind == "O":
                g = rng.choice(names)
                steps.append(Output(grippers[g], rng.random() < 0.5, g))
            elif kind == "P":
                steps.append(Publish(k))
            elif kind == "D":
                steps.append(Dwell(0.5))
            elif kind == "W":
                steps.append(WaitPeer("R2", k))
        warning = rng.choice((None, "NOT FOR A REAL CELL: test", "two\nlines"))
        prog = _prog(steps, pts, grippers, warning)
        expected = len(krl.write_src(prog, f"plan {trial}").splitlines())
        assert krl.src_line_count(prog, f"plan {trial}") == expected, (trial, steps)
        if steps:
            cut = rng.randrange(len(steps))
            parts = (Part("PLY_R1_A", ("A", "B"), 0), Part("PLY_R1_B", ("C\rD",), cut))
            split = dataclasses.replace(prog, parts=parts)
            assert krl.src_line_count(split, "p") == len(krl.write_src(split, "p").splitlines())
