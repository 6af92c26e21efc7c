"""The per-robot program as data: points, motions with speeds, gripper outputs and handshakes.

Built from the plan's timeline (``core.motion.timeline``): every waypoint of a robot becomes a point
(joints A1..A6 and E1 from ``core.robot.kinematics.solve`` on the flange pose the pads need, continuous
from the previous point). A move is LIN where the pads go straight near the table or the mould with the
carriage still (approach → grip, lift, over → drop, retreat), PTP elsewhere; its speed is the one that
makes the controller model (:mod:`.replay`) take the plan's time for it at 100 % override, capped by the
model's limits. Where the pose does not change the program dwells (``WAIT SEC``: process time such as
the vacuum build-up or the drape, never an ordering).

Handshakes (:func:`handshakes`): each robot publishes on its ``progress_out`` how many of its points it
has reached; before a move that starts at plan time t it waits until every other robot has reached all
its points the plan had reached by t. So two motions run at the same time only where their plan
intervals overlap, whatever the speed override: the team's common carry (both robots' points share
their times: a rendezvous at every point), the shared table and every phase pair the plan keeps apart
(they never overlap in the plan) keep the plan's order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..analysis import arm, arm_model
from ..base.errors import InputError
from ..inputs.cell import Robot
from ..inputs.io_map import RobotIo
from ..motion.timeline import Waypoint
from ..robot import ptp
from ..robot.kinematics import PoseRefused, fk, solve
from ..robot.model import ArmModel, Track

#: KSS 8.x interpolation cycle (s): the trajectories are sampled at it
CYCLE_S = 0.012
#: Cartesian limits of the LIN model (assumptions, KSS defaults: $VEL.CP ≤ 2 m/s, $ACC.CP 2.3 m/s²,
#: $VEL.ORI1 200 °/s, $ACC.ORI1 100 °/s²)
VEL_CP_MAX = 2.0
ACC_CP = 2.3
VEL_ORI_MAX = 200.0
ACC_ORI = 100.0
MIN_VEL_PCT = 1.0
#: the moves between these labels go straight (LIN) when the carriage stands still
LIN_LABELS = frozenset(
    {"grip", "vacuum", "lift", "drop", "descend", "touch", "roll", "release", "retreat", "leave"}
)
#: the tool: the bar's middle STACK_MM out along the flange's X (docs/execution.md)
TOOL = (arm.STACK_MM, 0.0, 0.0, 0.0, 0.0, 0.0)


class Motion(StrEnum):
    PTP = "PTP"
    LIN = "LIN"


@dataclass(frozen=True)
class Point:
    """A target: axes A1..A6 (deg), E1 (mm); ``cart`` the TCP in the cell's frame ($BASE = BASE_CELL;
    x, y, z mm, A, B, C deg, KUKA's ZYX) for a LIN target."""

    name: str
    axes: tuple[float, ...]
    cart: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Move:
    point: str
    motion: Motion
    vel: float  # PTP: % of every axis's top speed ($VEL_AXIS, $VEL_EXTAX); LIN: $VEL.CP m/s
    ori: float = 0.0  # LIN: $VEL.ORI1 deg/s


@dataclass(frozen=True)
class Dwell:
    seconds: float


@dataclass(frozen=True)
class Output:
    number: int
    on: bool
    gripper: str


@dataclass(frozen=True)
class Publish:
    count: int


@dataclass(frozen=True)
class WaitPeer:
    peer: str
    count: int


Step = Move | Dwell | Output | Publish | WaitPeer


@dataclass(frozen=True)
class Program:
    robot: str
    model: ArmModel
    track: Track
    io: RobotIo
    start: tuple[float, ...]  # the axes before the first move (the home point)
    base: tuple[float, ...]  # BASE_CELL: the cell's frame in the robot's $WORLD (ROBROOT at E1 = 0)
    e1_dir: tuple[float, float, float]  # E1's direction in $WORLD: ROBROOT at E1 = a is $WORLD + a·e1_dir
    points: tuple[Point, ...]
    steps: tuple[Step, ...]
    warning: str | None = None  # --force: the plan's motion check was not clean

    def robroot(self, e1_mm: float) -> np.ndarray:
        """ROBROOT in $WORLD with the carriage at ``e1_mm``."""
        m = np.eye(4)
        m[:3, 3] = e1_mm * np.asarray(self.e1_dir, float)
        return m

    def local(self, cart, e1_mm: float) -> np.ndarray:
        """A cell-frame TCP pose as the TCP in the robot's base frame with the carriage at ``e1_mm``."""
        return np.linalg.inv(self.robroot(e1_mm)) @ matrix_of(self.base) @ matrix_of(cart)

    def point(self, name: str) -> Point:
        for p in self.points:
            if p.name == name:
                return p
        raise KeyError(name)


# ---------------------------------------------------------------------------------------- frames


def abc_of(r: np.ndarray) -> tuple[float, float, float]:
    """KUKA's A, B, C (deg) of a rotation: R = Rz(A)·Ry(B)·Rx(C)."""
    b = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(math.cos(b)) > 1e-9:
        a, c = math.atan2(r[1, 0], r[0, 0]), math.atan2(r[2, 1], r[2, 2])
    else:
        a, c = math.atan2(-r[0, 1], r[1, 1]), 0.0
    return math.degrees(a), math.degrees(b), math.degrees(c)


def matrix_of(frame) -> np.ndarray:
    """4×4 of (x, y, z, A, B, C)."""
    x, y, z, a, b, c = (float(v) for v in frame)
    a, b, c = math.radians(a), math.radians(b), math.radians(c)
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    m = np.eye(4)
    m[:3, :3] = (
        np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1.0]])
        @ np.array([[cb, 0, sb], [0, 1.0, 0], [-sb, 0, cb]])
        @ np.array([[1.0, 0, 0], [0, cc, -sc], [0, sc, cc]])
    )
    m[:3, 3] = (x, y, z)
    return m


def frame_of(m: np.ndarray) -> tuple[float, ...]:
    return (*(float(v) for v in m[:3, 3]), *abc_of(m[:3, :3]))


def tcp(model: ArmModel, axes) -> np.ndarray:
    """The TCP (bar middle) in the robot's base frame for joints A1..A6."""
    return fk(model, np.asarray(axes, float)[:6]) @ matrix_of(TOOL)


# ---------------------------------------------------------------------------------------- points


def _merged(wps: list[Waypoint]) -> list[tuple[Waypoint, tuple[str, ...]]]:
    """Waypoints with strictly increasing times (the later of two at one instant kept), with the labels
    of every waypoint merged into each: handshakes need strictly increasing point times."""
    out: list[tuple[Waypoint, tuple[str, ...]]] = []
    for w in wps:
        if out and w.t - out[-1][0].t < 1e-6:
            out[-1] = (w, (*out[-1][1], w.label))
        else:
            out.append((w, (w.label,)))
    return out


def _active(w: Waypoint) -> dict[str, np.ndarray]:
    return {g: m for g, m in w.contacts.items() if g not in w.passive}


def _mm(m: np.ndarray) -> np.ndarray:
    out = m.copy()
    out[:3, 3] *= 1000.0
    return out


def _solve(robot: Robot, local: np.ndarray, prev: np.ndarray):
    try:
        return solve(robot.model, local, prev, keep_config=True).q
    except PoseRefused:
        return solve(robot.model, local, prev).q


def joints_at(robot: Robot, wps: list[Waypoint], where: str) -> list[np.ndarray]:
    """Per waypoint the axes A1..A6, E1 (deg, mm): the flange holding its active pads as the rig holds
    them (``core.analysis.arm_model.flange_of``), turned half a turn only where it must be."""
    prev = np.array(arm_model.START_DEG)
    turned = False
    out = []
    for w in wps:
        a = w.carriage_m * 1000.0
        base = arm_model.base_frame(robot, a)
        pads = {g: _mm(m) for g, m in _active(w).items()}
        if not pads:
            flanges = [(False, base @ arm_model.home_pose())]
        elif len(pads) == 1:
            flanges = [(t, arm_model.flange_of(robot, pads, t)) for t in (turned, not turned)]
        else:
            flanges = [(False, arm_model.flange_of(robot, pads, False))]
        q, err = None, None
        for t, f in flanges:
            try:
                q = _solve(robot, np.linalg.inv(base) @ f, prev)
                turned = t
                break
            except PoseRefused as e:
                err = err or e
        if q is None:
            raise InputError(
                f"{where}: robot {robot.id} cannot reach its {w.label} point at {w.t:.2f} s: {err}"
            )
        prev = q
        out.append(np.append(q, a))
    return out


# ---------------------------------------------------------------------------------------- speeds


def ptp_time(model: ArmModel, track: Track, q0, q1, pct: float) -> float:
    """The controller's synchronised PTP at ``pct`` % of every axis's speed (accelerations 100 %)."""
    s = pct / 100.0
    m = ArmModel(
        model.name,
        model.geometry,
        tuple(type(j)(j.name, j.min_deg, j.max_deg, j.speed_deg_s * s, j.accel_deg_s2) for j in model.joints),
    )
    t = Track(track.min_mm, track.max_mm, track.speed_mm_s * s, track.accel_mm_s2)
    return ptp.ptp(m, q0, q1, t).duration


def lin_time(
    length_mm: float, angle_deg: float, vel_m_s: float, ori_deg_s: float, scale: float = 1.0
) -> float:
    """LIN of ``length_mm`` turning ``angle_deg``: the slower of the path's and the orientation's
    trapezoids (override ``scale``: speeds × scale, accelerations × scale²)."""
    tp = ptp.axis_time(length_mm, vel_m_s * 1000.0 * scale, ACC_CP * 1000.0 * scale * scale)
    to = ptp.axis_time(angle_deg, ori_deg_s * scale, ACC_ORI * scale * scale)
    return max(tp, to)


def _bisect(f, target: float, lo: float, hi: float) -> float:
    """The largest x in lo..hi with f(x) >= target for a decreasing f (hi when even f(hi) is slower)."""
    if f(hi) >= target:
        return hi
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if f(mid) >= target:
            lo = mid
        else:
            hi = mid
    return lo


def rotation_angle_deg(r0: np.ndarray, r1: np.ndarray) -> float:
    c = (np.trace(r0.T @ r1) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


# ---------------------------------------------------------------------------------------- program


def handshakes(times: dict[str, list[float]], robot: str, k: int) -> dict[str, int]:
    """Before the move into point ``k`` of ``robot`` (points 1.. after the start; ``times[r][0]`` the
    start): per other robot, how many of its points the plan had reached when this move starts."""
    t = times[robot][k - 1]
    return {peer: sum(1 for s in ts[1:] if s <= t + 1e-6) for peer, ts in times.items() if peer != robot}


def build(
    robots: dict[str, Robot], waypoints: dict[str, list[Waypoint]], where: str, warning: str | None = None
) -> dict[str, Program]:
    """Every robot's :class:`Program` from its waypoints (``robots``: the cell's robots by id)."""
    merged = {rid: _merged(wps) for rid, wps in waypoints.items()}
    times = {rid: [w.t for w, _ in m] for rid, m in merged.items()}
    out = {}
    for rid, m in merged.items():
        robot = robots[rid]
        if robot.model is None:
            raise InputError(
                f"{where}: robot {rid} names no model in the cell: a robot program needs the real arm"
            )
        if robot.io is None:
            raise InputError(f"{where}: robot {rid} has no io map in the cell (docs/cell.md, I/O map)")
        wps = [w for w, _ in m]
        axes = joints_at(robot, wps, where)
        n = len(wps) - 1
        if n > robot.io.progress_out.max_count:
            raise InputError(
                f"{where}: robot {rid} has {n} points but its progress_out counts to "
                f"{robot.io.progress_out.max_count}: give it more signals"
            )
        track = robot.track
        points, steps = [], []
        waited = dict.fromkeys(robots, 0)
        on: set[str] = set()
        for k in range(1, len(wps)):
            for peer, c in handshakes(times, rid, k).items():
                if c > waited.get(peer, 0):
                    if peer not in robot.io.peer_progress_in:
                        raise InputError(
                            f"{where}: robot {rid} must wait for robot {peer} but its io map has no "
                            f"peer_progress_in for {peer}"
                        )
                    steps.append(WaitPeer(peer, c))
                    waited[peer] = c
            w0, w1 = wps[k - 1], wps[k]
            q0, q1 = axes[k - 1], axes[k]
            plan_s = w1.t - w0.t
            name = f"P{k}"
            labels = m[k][1]
            if float(np.max(np.abs(q1 - q0))) < 1e-6:
                steps.append(Dwell(round(plan_s, 3)))
            else:
                straight = (
                    any(lab in LIN_LABELS for lab in labels)
                    and abs(q1[6] - q0[6]) < 0.5
                    and set(_active(w0)) == set(_active(w1))
                    and _active(w1)
                )
                cell_tcp = arm_model.base_frame(robot, q1[6]) @ tcp(robot.model, q1)
                steps.extend(_move(robot, track, q0, q1, plan_s, name, points, bool(straight), cell_tcp))
            for g in sorted(_active(w1)) if "grip" in labels else ():
                steps.append(Output(robot.io.grippers[g], True, g))
                on.add(g)
            if "release" in labels:
                for g in sorted(on & set(_active(w1))):
                    steps.append(Output(robot.io.grippers[g], False, g))
                    on.discard(g)
            steps.append(Publish(k))
        b0 = arm_model.base_frame(robot, 0.0)
        out[rid] = Program(
            rid,
            robot.model,
            track,
            robot.io,
            tuple(float(v) for v in axes[0]),
            frame_of(np.linalg.inv(b0)),
            tuple(float(v) for v in b0[:3, :3].T @ np.asarray(robot.axis.direction, float)),
            tuple(points),
            tuple(steps),
            warning,
        )
    return out


def _move(
    robot: Robot, track: Track, q0, q1, plan_s: float, name: str, points: list, straight: bool, cell_tcp
) -> list[Step]:
    model = robot.model
    if straight:
        p0, p1 = tcp(model, q0), tcp(model, q1)
        length = float(np.linalg.norm(p1[:3, 3] - p0[:3, 3]))
        angle = rotation_angle_deg(p0[:3, :3], p1[:3, :3])
        k = _bisect(lambda s: lin_time(length, angle, VEL_CP_MAX * s, VEL_ORI_MAX * s), plan_s, 0.005, 1.0)
        vel, ori = round(VEL_CP_MAX * k, 4), round(VEL_ORI_MAX * k, 3)
        points.append(Point(name, tuple(float(v) for v in q1), frame_of(cell_tcp)))
        steps: list[Step] = [Move(name, Motion.LIN, vel, ori)]
        took = lin_time(length, angle, vel, ori)
    else:
        pct = _bisect(lambda p: ptp_time(model, track, q0, q1, p), plan_s, MIN_VEL_PCT, 100.0)
        pct = round(pct, 2)
        points.append(Point(name, tuple(float(v) for v in q1)))
        steps = [Move(name, Motion.PTP, pct)]
        took = ptp_time(model, track, q0, q1, pct)
    if plan_s - took > 0.0015:  # slower than the slowest speed: the rest is a dwell
        steps.append(Dwell(round(plan_s - took, 3)))
    return steps
