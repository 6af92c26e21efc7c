"""The carried ply's envelope (core.checks.clearance.envelope), worked out by hand: a robot whose arm
stays in its zero pose carries a 1000 x 500 mm ply straight along its rail, so its contact frame is the
world's frame translated at the carriage's speed and the envelope is the ply's rectangle grown by
sqrt(2) x the sag allowance on every side."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plyteam.core.checks.clearance.bodies import Poses, RobotBodies
from plyteam.core.checks.clearance.envelope import Carry, Envelope
from plyteam.core.checks.clearance.sweep import Fixed, sweep
from plyteam.core.motion.layout import GripperLayout, RobotLayout
from plyteam.core.motion.trajectory import Trajectory, geometry_of

SAG = 0.1  # m: the allowance is sqrt(2) * 0.1 = 0.141421 m
A = math.sqrt(2) * SAG
V = 0.5  # m/s along +X, from 0 to 10 s: the carriage goes from 0 to 5 m


def _robot(rid: str, y: float) -> RobotLayout:
    return RobotLayout(
        id=rid,
        axis_origin=np.array([0.0, y, 0.0]),
        axis_dir=np.array([1.0, 0.0, 0.0]),
        axis_min_m=-10.0,
        axis_max_m=10.0,
        table_axis_m=0.0,
        base_height_m=0.5,
        facing=np.array([1.0, 0.0, 0.0]),
        grippers=(GripperLayout(f"{rid}.G1", "snake", 0.15, 0.6),),
    )


def _bodies(robot: RobotLayout, speed: float = V) -> RobotBodies:
    """Zero pose, the contact frame on the flange (no offset, no turn): world-aligned, Z up."""
    times = np.array([0.0, 10.0])
    traj = Trajectory(
        robot,
        geometry_of(robot),
        times,
        speed * times,
        np.zeros((2, 6)),
        np.zeros((2, 1, 3)),
        np.tile([1.0, 0.0, 0.0, 0.0], (2, 1, 1)),
        np.array([0.4, 0.4]),
        np.zeros((2, 1)),
        ("a", "b"),
    )
    return RobotBodies.of(traj)


def _flange(robot: RobotLayout) -> np.ndarray:
    """The flange (= contact origin) at carriage 0 in the world, from the zero pose's joint positions."""
    return robot.axis_origin + [0.0, 0.0, robot.base_height_m] + geometry_of(robot).joints_zero()["flange"]


def _rectangle(centre: np.ndarray, dx: float = 0.5, dy: float = 0.25) -> np.ndarray:
    return np.array([centre + [sx * dx, sy * dy, 0.0] for sx in (-1, 1) for sy in (-1, 1)])


def _block(centre, half) -> Fixed:
    return Fixed(
        Poses(np.array([[centre]], float), np.eye(3)[None, None], np.array([[half]], float)), ("block",)
    )


def test_a_straight_carry_passes_a_block_by_the_hand_computed_margin():
    robot = _robot("R1", 0.0)
    b = _bodies(robot)
    f = _flange(robot)
    carry = Carry("P1", ("R1",), (("R1", "R1.G1"),), 0.0, 0.0, 10.0)
    env = Envelope.build(_rectangle(f), 0.0, carry, {"R1": b}, SAG)
    assert env.lo[0] == pytest.approx([-0.5 - A, -0.25 - A, -A])
    assert env.hi[0] == pytest.approx([0.5 + A, 0.25 + A, A])
    # a 0.2 m cube beside the path, its near face 0.25 + A + 0.06 m from the ply's centre line: 60 mm
    block = _block(f + [2.0, 0.25 + A + 0.06 + 0.1, 0.0], (0.1, 0.1, 0.1))
    res = sweep(env, block, 0.0, 10.0)
    assert not res.contacts
    assert res.min_d == pytest.approx(0.06, abs=1e-3)
    assert 0.06 - 1e-3 - 1e-9 <= res.lower_bound <= 0.06 + 1e-9
    # the same cube 10 mm into the envelope's side: touching while it overlaps in x, i.e. from
    # x(t) + 0.5 + A = 2 - 0.1 to x(t) - 0.5 - A = 2 + 0.1: t = (1.4 - A) / V .. (2.6 + A) / V
    into = _block(f + [2.0, 0.25 + A - 0.01 + 0.1, 0.0], (0.1, 0.1, 0.1))
    hit = sweep(env, into, 0.0, 10.0)
    assert len(hit.contacts) == 1
    t0, t1, parts = hit.contacts[0]
    assert t0 == pytest.approx((1.4 - A) / V, abs=0.021)
    assert t1 == pytest.approx((2.6 + A) / V, abs=0.021)
    assert parts == ["P1@R1.G1/block"]


def test_the_sag_allowance_below_the_pads_is_what_a_low_block_meets():
    robot = _robot("R1", 0.0)
    b = _bodies(robot)
    f = _flange(robot)
    carry = Carry("P1", ("R1",), (("R1", "R1.G1"),), 0.0, 0.0, 10.0)
    env = Envelope.build(_rectangle(f), 0.0, carry, {"R1": b}, SAG)
    # a block whose top lies 0.12 m below the ply: inside the allowance (0.1414 m), flagged
    low = _block(f + [3.0, 0.0, -0.12 - 0.1], (0.1, 0.1, 0.1))
    assert sweep(env, low, 0.0, 10.0).contacts
    # 0.16 m below: clear by 0.16 - A = 18.6 mm
    deeper = sweep(env, _block(f + [3.0, 0.0, -0.16 - 0.1], (0.1, 0.1, 0.1)), 0.0, 10.0)
    assert not deeper.contacts
    assert deeper.min_d == pytest.approx(0.16 - A, abs=1e-3)


def test_a_team_carry_spans_both_robots_and_grows_by_their_relative_drift():
    r1, r2 = _robot("R1", 0.0), _robot("R2", 0.8)
    f1 = _flange(r1)
    flat = _rectangle(f1 + [0.0, 0.4, 0.0], 0.25, 0.5)  # 500 x 1000 mm across both flanges, 0.8 m apart
    carry = Carry("P1", ("R1", "R2"), (("R1", "R1.G1"), ("R2", "R2.G1")), 0.0, 0.0, 10.0)
    together = {"R1": _bodies(r1), "R2": _bodies(r2)}
    env = Envelope.build(flat, 0.0, carry, together, SAG)
    # moving as one: the drift bound is the sampling's slack only (at most half of 5 mm)
    assert 0.0 <= env.drift <= 0.0025 + 1e-9
    # R1's box covers the ply out to R2's side: from y = -0.1 to 0.9 about R1's flange
    assert env.lo[0][1] <= -0.1 - A and env.hi[0][1] >= 0.9 + A
    # a cube 60 mm beyond R2's edge of the ply (outside R1's own reach of 0.25 m) is 60 mm away
    grown = float(env.allowance[0]) - A
    block = _block(f1 + [2.0, 0.9 + A + grown + 0.06 + 0.1, 0.0], (0.1, 0.1, 0.1))
    res = sweep(env, block, 0.0, 10.0)
    assert not res.contacts and res.min_d == pytest.approx(0.06, abs=1e-3)
    # R2 lags 0.01 m/s behind: 0.1 m apart after the 10 s carry, and the bound holds it
    apart = {"R1": _bodies(r1), "R2": _bodies(r2, V - 0.01)}
    drift = Envelope.build(flat, 0.0, carry, apart, SAG).drift
    assert 0.1 - 1e-9 <= drift <= 0.1 + 0.0025 + 1e-9


@pytest.mark.slow
def test_the_check_adds_the_carried_plies_pairs_only_when_asked():
    """On the KR 210 handshake plan (K1 carried by R1, K4 by R2): with ``carried_plies`` each carried ply
    is paired with the other robot, the tool and the table, over a span inside its own carry (after its
    pick, before its place ends, to the frame: the events are keyed at the simulation's frames); by default
    no pair of a ply is checked."""
    from plyteam.core.checks.clearance.check import check_plan
    from plyteam.core.model.kinds import ActionKind
    from plyteam.core.model.plan import read_plan
    from plyteam.core.model.sim_options import SimOptions

    path = "tests/data/kr210_cell/table_handshake.plan.json"
    plan = read_plan(path)
    on = check_plan(path, carried_plies=True)
    pairs = {tuple(c["between"]): c for c in on["clearance"] if "@" in c["between"][0]}
    carriers = {p: plan.action(ActionKind.PICK, p).robots[0] for p in ("K1", "K4")}
    want = {(f"{p}@{r}", x) for p, r in carriers.items() for x in ({"R1", "R2"} - {r}) | {"tool", "table"}}
    assert set(pairs) == want
    for (name, _), c in pairs.items():
        ply = name.split("@")[0]
        pick, place = plan.action(ActionKind.PICK, ply), plan.action(ActionKind.PLACE, ply)
        t0, t1 = c["time_range_s"]
        frame = SimOptions().time_scale / SimOptions().fps
        assert pick.end_s - frame <= t0 < t1 <= place.end_s + frame
        assert c["ply"] == ply and c["allowance_mm"] > 0
    off = check_plan(path)
    assert not [c for c in off["clearance"] if "@" in c["between"][0]]
