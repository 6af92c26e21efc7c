"""``plyteam simulate PLAN --program DIR`` (issue 21): the exported programs read back, replayed with a
speed override and checked for clearance on the replay's motion; bad program folders in one line.

The plan (tests/data/kr210_cell/table_handshake.plan.json, see tests/test_execution_export.py): K1 by R1,
K4 by R2 picking after R1 lifted K1 off the shared table; R2 may only leave its park when R1 has
published its point 5 (clear: R1's ply 1 m towards the tool and 0.5 m up).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.execution import parse, replay, replayed
from plyteam.core.execution.program import Dwell, Move, Point, Program, Publish, WaitPeer
from plyteam.core.inputs.io_map import RobotIo, SignalRange
from plyteam.core.robot.catalogue import KR210_R2700_2
from plyteam.core.robot.model import Track

ROOT = Path(__file__).resolve().parents[1]
PLAN = ROOT / "tests" / "data" / "kr210_cell" / "table_handshake.plan.json"
HOME = (0.0, -90.0, 90.0, 0.0, 45.0, 0.0, 0.0)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "plyteam.core", *args], capture_output=True, text=True, cwd=ROOT.parent
    )


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("simprog") / "programs"
    r = _cli("export", str(PLAN), "--out", str(out), "--format", "krl", "--force")  # joint-limit verdicts
    assert r.returncode == 0, r.stderr
    return out


def _prog(robot: str, steps, points, peers=None) -> Program:
    return Program(
        robot,
        KR210_R2700_2,
        Track(0.0, 6000.0, 500.0, 1000.0),
        RobotIo({f"{robot}.G1": 1}, SignalRange(101, 108), peers or {}),
        HOME,
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        tuple(points),
        tuple(steps),
    )


def _axes(a1: float) -> tuple[float, ...]:
    return (a1, -90.0, 90.0, 0.0, 45.0, 0.0, 0.0)


def test_the_replay_maps_wall_time_to_plan_time_through_moves_waits_and_dwells():
    """By hand: R2 waits for R1's point 1 (R1's 2 s move at 50 %), moves 1 s, dwells 0.5 s, moves 1 s.
    Plan time: 0 .. 1 (move) .. 1.5 (dwell) .. 2.5 (move); wall time: wait 0..2, then 2..3, 3..3.5, 3.5..4.5."""
    r1 = _prog("R1", [Move("P1", 2.0), Publish(1)], [Point("P1", _axes(20.0))], {"R2": SignalRange(101, 108)})
    r2 = _prog(
        "R2",
        [WaitPeer("R1", 1), Move("P1", 1.0), Publish(1), Dwell(0.5), Move("P2", 1.0), Publish(2)],
        [Point("P1", _axes(10.0)), Point("P2", _axes(-10.0))],
        {"R1": SignalRange(101, 108)},
    )
    runs = replay.run({"R1": r1, "R2": r2}, {"R1": 0.5})
    assert runs["R1"].published[1] == pytest.approx(4.0)  # 2 s at 50 %
    got = [(a.t, a.plan_t, a.axes[0]) for a in replayed.anchors(r2, runs["R2"])]
    want = [(0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (5.0, 1.0, 10.0), (5.5, 1.5, 10.0), (6.5, 2.5, -10.0)]
    assert np.allclose(got, want)


def test_overrides_are_parsed_in_percent_and_bad_ones_refused():
    assert replayed.parse_override("R1=50, R2=80") == {"R1": 0.5, "R2": 0.8}
    assert replayed.parse_override(None) == {}
    for bad in ("R1", "R1=fast", "=50"):
        with pytest.raises(InputError, match="give ROBOT=PERCENT"):
            replayed.parse_override(bad)


@pytest.mark.slow
def test_r1_at_half_speed_keeps_every_precedence_and_collides_nowhere(exported):
    out = replayed.simulate_program(PLAN, exported, {"R1": 0.5})
    r1, r2 = out.runs["R1"], out.runs["R2"]
    cleared = r1.published[5]
    # R1's moves take twice as long: its clear point comes well after the plan's 7.13 s
    assert cleared > 7.13 + 2.0
    first_motion = next(s.t0 for s in r2.segments if s.profile is not None)
    assert first_motion >= cleared - 1e-9
    # every wait of either robot ends no earlier than the peer published what it waited for
    for r, other in ((r1, r2), (r2, r1)):
        for _t0, t1, _peer, count in r.waits:
            assert t1 >= other.published[count] - 1e-9
    assert out.collisions == 0, out.lines
    # the plan's own motion (check_plan, keyed at 0.1 s or at the video's frames) has one self contact:
    # R2's bar against its A1 turret at 21.59..22.11 s; the replay has it where R2 gets there, later by
    # the time R2 waited for the slowed R1
    selfs = out.report["self_contacts"]
    assert [c["robot"] for c in selfs] == ["R2"] and selfs[0]["parts_seen"] == ["R2_beam/R2_A1"]
    assert selfs[0]["time_s"][0] > 21.59 + 5.0
    assert out.lines[-1].startswith("verdict COLLISION: 0 collision ranges")
    # the replay is longer than the plan (R1 at half speed, R2 waiting for it)
    assert float(out.lines[1].split()[1]) > 35.61


@pytest.mark.slow
def test_the_replayed_joints_are_the_programs(exported):
    """The trajectory the check runs on moves the arm as the controller model does (not as the plan)."""
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.core.motion.kinematics import kuka_of_rig
    from plyteam.core.motion.layout import load_layout
    from plyteam.core.motion.timeline import robot_waypoints
    from plyteam.core.motion.trajectory import Trajectory

    progs = parse.read_programs(exported)
    runs = replay.run(progs, {"R1": 0.5})
    end = replay.makespan(runs)
    lay = load_layout(PLAN, cloth=False)
    wps = robot_waypoints(lay, SimOptions().settle_s, 0.1)
    for rb in lay.robots:
        plan = Trajectory.of(rb, wps[rb.id], 10.0, 1.0)
        tr, dev = replayed.replayed_trajectory(progs[rb.id], runs[rb.id], plan, rb.id)
        assert dev < 1e-3  # the .dat's four decimals
        times, axes = replay.trajectory(progs[rb.id], runs[rb.id], end)
        q = np.array([kuka_of_rig(tr.state(float(t)).q) for t in times[::25]])
        assert np.abs(q - axes[::25, :6]).max() < 1e-6
        e1 = np.array([1000 * tr.state(float(t)).carriage_m for t in times[::25]])
        assert np.abs(e1 - axes[::25, 6]).max() < 1e-6


def _refused(*args: str) -> str:
    r = _cli("simulate", str(PLAN), *args)
    assert r.returncode == 2, r.stdout + r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
    return r.stderr


def test_a_missing_program_folder_is_one_line(tmp_path):
    assert "no such program folder" in _refused("--program", str(tmp_path / "nope"))
    assert "no .src programs" in _refused("--program", str(tmp_path))


@pytest.mark.slow
def test_a_bad_program_folder_is_one_line(exported, tmp_path):
    lonely = tmp_path / "lonely"
    lonely.mkdir()
    shutil.copy(exported / "PLY_R1.src", lonely)
    assert "no PLY_R1.dat beside it" in _refused("--program", str(lonely))
    # R2's program missing
    half = tmp_path / "half"
    half.mkdir()
    for f in ("PLY_R1.src", "PLY_R1.dat"):
        shutil.copy(exported / f, half)
    assert "no program for robot R2 of the plan" in _refused("--program", str(half))
    # a program written for another cell: its robot is a KR 240, or its rail is another length
    for old, new, what in (
        (";PLYTEAM MODEL KR 210 R2700-2", ";PLYTEAM MODEL KR 240 R2900-2", "model"),
        (";PLYTEAM E1 0 6000 ", ";PLYTEAM E1 0 22869.6 ", "E1 range"),
    ):
        other = tmp_path / what.replace(" ", "_")
        shutil.copytree(exported, other)
        dat = other / "PLY_R2.dat"
        text = dat.read_text()
        assert old in text
        dat.write_text(text.replace(old, new))
        err = _refused("--program", str(other))
        assert f"PLY_R2.dat: the program's {what}" in err and "another cell" in err, err
    assert "needs --program" in _refused("--override", "R1=50")
    assert "must be 1..100 %" in _refused("--program", str(exported), "--override", "R1=500")


@pytest.mark.slow
def test_the_reports_replay_block_is_the_controller_models_run(exported):
    """``replay_keys.load(...).summary()``: the typed ``Replay`` of the report, against the controller
    model's run made here on its own (``replay.run`` of the programs read back)."""
    from plyteam.core.execution import replay_keys
    from plyteam.core.model import report as rp

    got = replay_keys.load(PLAN, exported, {"R1": 0.5}).summary()
    assert isinstance(got, rp.Replay)
    runs = replay.run(parse.read_programs(exported), {"R1": 0.5})
    assert got.program == str(exported.resolve()) and got.override_percent == {"R1": 50.0, "R2": 100.0}
    assert got.makespan_s == pytest.approx(replay.makespan(runs), abs=5e-4)
    assert got.plan_makespan_s == pytest.approx(json.loads(PLAN.read_text())["makespan_s"], abs=5e-4)
    for rid, run in runs.items():
        blocked = sum(t1 - t0 for t0, t1, _peer, _count in run.waits)
        assert got.waits[rid].handshakes == len(run.waits)
        assert got.waits[rid].blocked_s == pytest.approx(blocked, abs=5e-4)
    assert got.waits["R2"].blocked_s > 2.0  # R2 waits for the slowed R1 to clear the table
    assert got.points_from_plan_deg < 1e-3  # the .dat's four decimals
    assert rp.Replay.from_json(json.loads(json.dumps(got.to_json()))) == got


def _events(ply: str, grip: float, release: float):
    from plyteam.core.motion.timeline import PlyEvents

    return PlyEvents(
        ply, ("R1",), ("R1.G1",), grip - 3, grip, grip + 1, grip + 1, grip + 5, grip + 6, release, release + 1
    )


def _motion(switch_times: list[tuple[float, bool]]):
    """A replay of one gripper on R1 whose clock is the plan's; its outputs at these plan times."""
    import types

    from plyteam.core.execution.replay_keys import Clock, ReplayMotion, Switch

    robot = types.SimpleNamespace(id="R1", grippers=[types.SimpleNamespace(id="R1.G1")])
    replay = types.SimpleNamespace(layout=types.SimpleNamespace(robots=[robot]), folder="progs")
    clock = Clock(np.array([0.0, 100.0]), np.array([0.0, 100.0]))
    return ReplayMotion(replay, {"R1": clock}, {"R1": [Switch(t, t, "R1.G1", on) for t, on in switch_times]})


def test_a_plys_grip_is_its_grippers_output_of_the_same_rank_a_leg_late_or_not():
    """A real arm's leg that the plan's split makes too short ends a key or two later (0.17 s on the
    sample's KR 210 cell): A's output 0.15 s after the plan's grip is still A's, B's is B's."""
    plan = {"A": _events("A", 10.0, 20.0), "B": _events("B", 40.0, 50.0)}
    got = _motion([(10.15, True), (20.0, False), (40.0, True), (50.15, False)]).ply_events(plan, 1.0)
    assert (got["A"].grip, got["A"].release, got["B"].grip, got["B"].release) == (10.15, 20.0, 40.0, 50.15)
    with pytest.raises(InputError, match="no output switching R1.G1 on near plan time 10.00 s .ply A."):
        _motion([(12.0, True), (20.0, False), (40.0, True), (50.0, False)]).ply_events(plan, 1.0)
    with pytest.raises(InputError, match="no output switching R1.G1 off near plan time 50.00 s .ply B."):
        _motion([(10.0, True), (20.0, False), (40.0, True)]).ply_events(plan, 1.0)
