"""The robot programs of the sample on two real KUKA KR 210 R2700-2 (tests/data/kr210_cell, R1's bar
spread to 3011 mm as in test_robot_sample_motion), keyed every 0.1 s as ``plyteam export`` keys them:
the joint-limit verdicts (``program.limit_verdicts``) fall neither at a handshake nor on a wrap's roll.

Before: every handshake was a ``WAIT FOR``, which stops the advance run, so a robot moving through a
point where it waits for its partner had to stop there within one key (675 of the verified plan's 720
verdicts, E1 from 500 mm/s to rest in 0.1 s); and a wrap's descent and roll (P06, a team) had the
time of one PTP from the hover to the drop while the roll turns the pads by the wrap's angle through a
near-singular wrist (R1's A2 at 206 deg/s against 111, A4 and A6 over their top speeds). And none at
all: a single gripper's bar that turns half a turn in the air is part of the carry's timed path
(``timeline.BarTurn``); before, it was eased over a time window on top of a carry timed without it
(12 verdicts on this plan, R1's A6 at up to 169 deg/s² against 107 at 80.5 s and 587.5-588.5 s)."""

from __future__ import annotations

import numpy as np
from kr210_poses import plan_sample
from plyteam.core.execution import program
from plyteam.core.inputs.cell import load_cell
from plyteam.core.model.plan import read_plan
from plyteam.core.model.sim_options import SimOptions
from plyteam.core.motion import rig
from plyteam.core.motion.layout import load_layout
from plyteam.core.motion.timeline import action_phases, robot_waypoints
from plyteam.core.motion.trajectory import Trajectory, geometry_of


def test_no_joint_limit_verdict_at_a_handshake_or_on_a_roll(tmp_path):
    plan = plan_sample(tmp_path)
    doc = read_plan(plan)
    layout = load_layout(plan, cloth=False, plan=doc)
    phases = action_phases(layout)
    wps = robot_waypoints(layout, SimOptions().settle_s, program.KEY_S, phases)
    trajs = {r.id: Trajectory.of(r, wps[r.id], 1.0 / program.KEY_S, 1.0) for r in layout.robots}
    robots = {r.id: r for r in load_cell(tmp_path / "cell.json").robots}
    progs = program.build(robots, trajs, wps, "sample", None, program.KEY_S, program.team_spans(doc))
    rolls = 0
    verdicts = []
    turning = 0  # lone single-gripper carries whose bar turns in the air, keyed with the turn in path space
    for r in layout.robots:
        shape_of = rig._shapes(r, geometry_of(r))
        for k, w in enumerate(wps[r.id]):
            if w.label == "clear" and len(w.contacts) == 1 and shape_of is not None:
                shaped = shape_of(wps[r.id], k, k + 4)  # the route's middle piece (clear -> top)
                turning += shaped is not None and shaped[1] is not None and bool(shaped[1].ramps)
    assert turning >= 1
    for rid, prog in progs.items():
        steps = prog.steps
        holds = [s for s in steps if isinstance(s, program.HoldFor)]
        assert holds, f"{rid}: the plan moves it through points where it waits for its partner"
        # a conditional stop sits inside a block: a move before it (its point) and a move after it
        for k, s in enumerate(steps):
            if isinstance(s, program.HoldFor):
                before = next(
                    x for x in reversed(steps[:k]) if not isinstance(x, program.Output | program.Publish)
                )
                assert isinstance(before, program.Move) and isinstance(steps[k + 1], program.Move)
        blocks = program.Blocks.of(prog)
        ends = np.concatenate([blocks.t[blocks.first[:-1]], blocks.t[blocks.first[1:] - 1]])
        # the wraps' rolls: from the touch to the drop, every one of this robot's
        touches = [w.t for w in wps[rid] if w.label == "touch"]
        drops = [next(w.t for w in wps[rid] if w.label == "drop" and w.t > t) for t in touches]
        rolls += len(touches)
        for v in program.limit_verdicts(prog):
            verdicts.append(v)
            assert np.abs(ends - v.t).min() > 1e-6, f"a verdict at a block's end (a stop): {v}"
            assert not any(t0 - 0.05 <= v.t <= t1 + 0.05 for t0, t1 in zip(touches, drops, strict=True)), v
    assert rolls >= 2  # P06's team roll, both robots
    assert verdicts == [], [str(v) for v in verdicts]
