"""The controller model that runs the programs (parsed back from the files) with a speed override per robot.

A documented stand-in for the KUKA controller, not KUKA's interpolator: every move starts and ends at rest
(exact positioning, no approximation); PTP is the synchronised trapezoid of ``core.robot.ptp`` with every
axis's speed at the program's ``$VEL_AXIS`` % and 100 % acceleration; LIN moves the TCP on the straight
line (orientation by the shortest rotation) with trapezoids of ``$VEL.CP`` / ``$ACC.CP`` and
``$VEL.ORI1`` / ``$ACC.ORI1``, the slower of the two leading; the joints of a LIN come from the inverse
kinematics at every interpolation cycle, in the configuration of the move's start. The override scales
speeds by ov and accelerations by ov² (KSS's program override); ``WAIT SEC`` is real time (no override).
A handshake blocks until the other robot's published counter reaches its value: the run is an exact
event simulation, so the wait ends at the instant the other robot publishes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..base.errors import InputError
from ..robot import ptp
from ..robot.kinematics import PoseRefused, solve
from ..robot.model import ArmModel, Track
from .program import (
    ACC_CP,
    ACC_ORI,
    CYCLE_S,
    TOOL,
    Dwell,
    Motion,
    Move,
    Output,
    Program,
    Publish,
    WaitPeer,
    lin_time,
    matrix_of,
    rotation_angle_deg,
    tcp,
)


@dataclass(frozen=True)
class Segment:
    """One move (or a hold) of a robot from ``t0`` to ``t1``: ``at(t)`` gives its axes."""

    t0: float
    t1: float
    start: np.ndarray
    end: np.ndarray
    profile: ptp.Ptp | None = None  # PTP
    lin: tuple | None = None  # LIN: (tcp0, tcp1, leading AxisProfile, leading distance)


@dataclass
class RobotRun:
    robot: str
    segments: list[Segment] = field(default_factory=list)
    published: dict[int, float] = field(default_factory=dict)  # count -> time
    outputs: list[tuple[float, str, bool]] = field(default_factory=list)  # (t, gripper, on)
    waits: list[tuple[float, float, str, int]] = field(default_factory=list)  # (from, to, peer, count)
    end_s: float = 0.0


def _scaled(model: ArmModel, track: Track, v: float, a: float) -> tuple[ArmModel, Track]:
    joints = tuple(
        type(j)(j.name, j.min_deg, j.max_deg, j.speed_deg_s * v, j.accel_deg_s2 * a) for j in model.joints
    )
    return ArmModel(model.name, model.geometry, joints), Track(
        track.min_mm, track.max_mm, track.speed_mm_s * v, track.accel_mm_s2 * a
    )


def _rot_about(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def _axis_of(r: np.ndarray) -> np.ndarray:
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else np.array([1.0, 0.0, 0.0])


def _lin_segment(prog: Program, t0: float, q0: np.ndarray, move: Move, ov: float) -> Segment:
    q1 = np.asarray(prog.point(move.point).axes, float)
    p0 = tcp(prog.model, q0)
    p1 = prog.local(prog.point(move.point).cart, float(q0[6]))
    length = float(np.linalg.norm(p1[:3, 3] - p0[:3, 3]))
    angle = rotation_angle_deg(p0[:3, :3], p1[:3, :3])
    dur = lin_time(length, angle, move.vel, move.ori, ov)
    tp = ptp.axis_time(length, move.vel * 1000.0 * ov, ACC_CP * 1000.0 * ov * ov)
    if tp >= ptp.axis_time(angle, move.ori * ov, ACC_ORI * ov * ov):
        lead = ptp._stretched(0.0, length, move.vel * 1000.0 * ov, ACC_CP * 1000.0 * ov * ov, dur)
        dist = length
    else:
        lead = ptp._stretched(0.0, angle, move.ori * ov, ACC_ORI * ov * ov, dur)
        dist = angle
    return Segment(t0, t0 + dur, q0, q1, lin=(p0, p1, lead, dist))


def _lin_at(prog: Program, seg: Segment, t: float, prev: np.ndarray) -> np.ndarray:
    p0, p1, lead, dist = seg.lin
    u = lead.at(t - seg.t0) / dist if dist > 0 else 1.0
    rel = p0[:3, :3].T @ p1[:3, :3]
    ang = math.radians(rotation_angle_deg(p0[:3, :3], p1[:3, :3]))
    m = np.eye(4)
    m[:3, :3] = p0[:3, :3] @ _rot_about(_axis_of(rel), u * ang) if ang > 1e-12 else p0[:3, :3]
    m[:3, 3] = (1 - u) * p0[:3, 3] + u * p1[:3, 3]
    flange = m @ np.linalg.inv(matrix_of(TOOL))
    try:
        q = solve(prog.model, flange, prev[:6], keep_config=True).q
    except PoseRefused as e:
        raise InputError(
            f"robot {prog.robot}: LIN to {seg.end!r} leaves the arm's ranges at {t:.3f} s: {e}"
        ) from None
    return np.append(q, seg.start[6])


def run(programs: dict[str, Program], override: dict[str, float] | None = None) -> dict[str, RobotRun]:
    """Run every program together; ``override`` per robot in (0, 1] (default 1)."""
    ov = {rid: 1.0 for rid in programs} | dict(override or {})
    for rid, v in ov.items():
        if rid not in programs:
            raise InputError(f"--override {rid}: no program for robot {rid} ({', '.join(programs)})")
        if not 0.01 <= v <= 1.0:
            raise InputError(f"--override {rid}={100 * v:g}: must be 1..100 %")
    runs = {rid: RobotRun(rid) for rid in programs}
    pc = dict.fromkeys(programs, 0)
    now = dict.fromkeys(programs, 0.0)
    q = {rid: np.asarray(p.start, float) for rid, p in programs.items()}
    count = dict.fromkeys(programs, 0)
    while True:
        progressed = False
        for rid, prog in programs.items():
            r = runs[rid]
            while pc[rid] < len(prog.steps):
                s = prog.steps[pc[rid]]
                if isinstance(s, WaitPeer):
                    if count.get(s.peer, 0) < s.count:
                        break  # blocked until the peer publishes
                    until = max(now[rid], runs[s.peer].published[s.count])
                    r.waits.append((now[rid], until, s.peer, s.count))
                    now[rid] = until
                elif isinstance(s, Dwell):
                    r.segments.append(Segment(now[rid], now[rid] + s.seconds, q[rid], q[rid]))
                    now[rid] += s.seconds
                elif isinstance(s, Output):
                    r.outputs.append((now[rid], s.gripper, s.on))
                elif isinstance(s, Publish):
                    count[rid] = s.count
                    r.published[s.count] = now[rid]
                elif isinstance(s, Move):
                    if s.motion is Motion.LIN:
                        seg = _lin_segment(prog, now[rid], q[rid], s, ov[rid])
                    else:
                        q1 = np.asarray(prog.point(s.point).axes, float)
                        f = s.vel / 100.0 * ov[rid]
                        model, track = _scaled(prog.model, prog.track, f, ov[rid] ** 2)
                        prof = ptp.ptp(model, q[rid], q1, track)
                        seg = Segment(now[rid], now[rid] + prof.duration, q[rid], q1, profile=prof)
                    r.segments.append(seg)
                    now[rid], q[rid] = seg.t1, seg.end
                pc[rid] += 1
                progressed = True
            r.end_s = now[rid]
        if all(pc[rid] >= len(p.steps) for rid, p in programs.items()):
            return runs
        if not progressed:
            stuck = ", ".join(
                f"{rid} at step {pc[rid]}" for rid, p in programs.items() if pc[rid] < len(p.steps)
            )
            raise InputError(f"the programs deadlock: {stuck} wait for each other")


def makespan(runs: dict[str, RobotRun]) -> float:
    return max(r.end_s for r in runs.values())


def trajectory(
    prog: Program, r: RobotRun, end_s: float, cycle_s: float = CYCLE_S
) -> tuple[np.ndarray, np.ndarray]:
    """The robot's axes (A1..A6 deg, E1 mm) at every interpolation cycle 0..``end_s``: (times, axes)."""
    n = int(math.floor(end_s / cycle_s + 1e-9)) + 1
    times = np.arange(n) * cycle_s
    out = np.empty((n, 7))
    q = np.asarray(prog.start, float)
    k = 0
    for i, t in enumerate(times):
        while k < len(r.segments) and r.segments[k].t1 < t - 1e-12:
            q = r.segments[k].end
            k += 1
        seg = r.segments[k] if k < len(r.segments) else None
        if seg is None or t < seg.t0:
            out[i] = q
        elif seg.profile is not None:
            out[i] = seg.profile.at(t - seg.t0)
        elif seg.lin is not None:
            prev = out[i - 1] if i else q
            out[i] = _lin_at(prog, seg, t, prev)
        else:
            out[i] = seg.start
    return times, out
