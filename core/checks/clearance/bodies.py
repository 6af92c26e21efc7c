"""The robots' bodies for the clearance check: the rig's boxes at an instant, and how fast any point of
each box can move over a segment of the piecewise linear motion (the bound conservative advancement
steps by; docs/safety.md).

A point p of link i moves with the carriage and joints 1..i: |v| ≤ |ė| + Σ_j |q̇_j| · |p − P_j|, P_j a
point on joint j's axis (its pivot). |p − P_j| ≤ Σ_{k=j}^{i−1} |P_{k+1} − P_k| + max |p − P_i| (each
term a distance within one rigid link, the same in every pose), so the lever arms are fixed numbers per
box. A gripper's boxes add the motion of the contact frame in the flange frame (its location's rate,
its orientation's: the normalised blend of two quaternions φ apart on the unit sphere turns at most
4·tan(φ/2)/T over a segment of T seconds) and of the snake's bend; the bar adds its change of length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...motion.kinematics import AXES
from ...motion.rig import (
    BEAM_HALF_M,
    PAD_M,
    SEGMENTS,
    base_boxes,
    beam_box,
    link_boxes,
    mast_box,
    pad_segments,
    rotation_of,
)
from ...motion.trajectory import Trajectory, boxes_of, chain, joint_pivots
from .geometry import Boxes

ARM, GRIPPER, BODY = "arm", "gripper", "body"
#: instants whose boxes a robot remembers
CACHE = 20_000


@dataclass(frozen=True, eq=False)
class RobotBodies:
    """One robot's boxes: names, the box in its frame, what it belongs to, and its lever arms."""

    traj: Trajectory
    names: tuple[str, ...]
    lo: np.ndarray  # (P, 3)
    hi: np.ndarray
    kind: tuple[str, ...]  # ARM (links A1..A6), GRIPPER (bar, masts, pads), BODY (base, carriage)
    #: (P, 6) bound of |p - P_j| over the box's points, 0 for joints that do not move it
    levers: np.ndarray
    gripper: np.ndarray  # (P,) index of the gripper a mast or pad belongs to, -1 else
    is_pad: np.ndarray  # (P,) bool
    is_beam: np.ndarray  # (P,) bool
    gripper_reach: np.ndarray  # (G,) bound of |p - contact origin| over a gripper's boxes, any bend
    pad_lever: np.ndarray  # (G,) bound of a pad point's distance from any joint of its chain
    _speeds: dict[tuple[int, bool], np.ndarray] = field(default_factory=dict, repr=False)
    _boxes: dict[float, Boxes] = field(default_factory=dict, repr=False)
    _plan: _FramePlan | None = field(default=None, repr=False)

    @property
    def robot(self) -> str:
        return self.traj.robot.id

    @classmethod
    def of(cls, traj: Trajectory) -> RobotBodies:
        robot, geom = traj.robot, traj.geom
        boxes = boxes_of(robot, geom)
        names = tuple(b.name for b in boxes)
        lo = np.array([b.lo for b in boxes], float)
        hi = np.array([b.hi for b in boxes], float)
        piv = joint_pivots(geom)
        step = np.linalg.norm(np.diff(piv, axis=0), axis=1)  # |P_{k+1} - P_k|, k = 1..5
        to_flange = float(np.linalg.norm(geom.joints_zero()["flange"] - piv[5]))
        links = {b.name: i for i, (_, b) in enumerate(link_boxes(robot, geom))}
        body = {b.name for b in base_boxes(robot)}
        gids = [g.id for g in robot.grippers]
        reach = []
        pad_lever = []
        for g in robot.grippers:
            m = mast_box(g.id)
            mast = float(np.linalg.norm(np.maximum(np.abs(m.lo), np.abs(m.hi))))
            chain = g.length_m / 2 + g.width_m / 2 + PAD_M
            reach.append(max(mast, chain))
            pad_lever.append(chain)
        kinds, levers, grip, pad, beam = [], [], [], [], []
        for b in boxes:
            corners = np.array(
                [
                    [x, y, z]
                    for x in (b.lo[0], b.hi[0])
                    for y in (b.lo[1], b.hi[1])
                    for z in (b.lo[2], b.hi[2])
                ]
            )
            lev = np.zeros(6)
            g_idx = -1
            if b.name in links:
                i = links[b.name]
                far = float(np.linalg.norm(corners - piv[i], axis=1).max())
                for j in range(i + 1):
                    lev[j] = float(step[j:i].sum()) + far
                kinds.append(ARM)
            elif b.name in body:
                kinds.append(BODY)
            else:
                kinds.append(GRIPPER)
                g_idx = next((k for k, gid in enumerate(gids) if b.name.startswith(f"{gid}_")), -1)
                # the flange's reach from each pivot; the box's own reach from the flange is added per
                # segment (it depends on the keyed bar length and gripper locations)
                for j in range(6):
                    lev[j] = float(step[j:].sum()) + to_flange
            levers.append(lev)
            grip.append(g_idx)
            pad.append(g_idx >= 0 and b.name != mast_box(gids[g_idx]).name)
            beam.append(b.name == beam_box(robot).name)
        return cls(
            traj,
            names,
            lo,
            hi,
            tuple(kinds),
            np.array(levers),
            np.array(grip),
            np.array(pad),
            np.array(beam),
            np.array(reach),
            np.array(pad_lever),
            _plan=_FramePlan.of(traj, names),
        )

    def boxes(self, t: float) -> Boxes:
        """The boxes at ``t`` (world); remembered, since every pair of this robot evaluates at its keys
        (the cache is emptied past :data:`CACHE` instants)."""
        hit = self._boxes.get(t)
        if hit is None:
            hit = Boxes.of(self.lo, self.hi, self._plan.frames(self.traj, t))
            if len(self._boxes) >= CACHE:
                self._boxes.clear()
            self._boxes[t] = hit
        return hit

    def speeds_cached(self, k: int, common: bool = True) -> np.ndarray:
        """:meth:`speeds`, computed once per segment (every pair and evaluation in it reads them)."""
        key = (k, common)
        if key not in self._speeds:
            self._speeds[key] = self.speeds(k, common)
        return self._speeds[key]

    def speeds(self, k: int, common: bool = True) -> np.ndarray:
        """(P,) bound of the speed (m/s) of any point of each box during segment ``k`` (times[k] ..
        times[k+1]); ``common=False`` leaves out the carriage, which moves every box of the robot alike
        (a robot against itself)."""
        tr = self.traj
        if len(tr.times) < 2:
            return np.zeros(len(self.names))
        dt = float(tr.times[k + 1] - tr.times[k])
        ends = (k, k + 1)
        qdot = np.abs(tr.q[k + 1] - tr.q[k]) / dt
        v = self.levers @ qdot
        # a gripper's boxes and the bar: their own reach from the flange, times the flange's turn rate
        wsum = float(qdot.sum())  # the flange turns at most at the sum of the joint rates
        spread = max(float(tr.spread[i]) for i in ends)
        beam_r = math.sqrt(0.08**2 + spread**2 + 0.05**2)
        loc_r = np.max(np.linalg.norm(tr.loc[list(ends)], axis=2), axis=0)  # (G,)
        reach = loc_r + self.gripper_reach
        g = self.gripper
        v = v + np.where(self.is_beam, wsum * beam_r + abs(float(tr.spread[k + 1] - tr.spread[k])) / dt, 0.0)
        own = g >= 0
        if own.any():
            dloc = np.linalg.norm(tr.loc[k + 1] - tr.loc[k], axis=1) / dt  # (G,)
            q0, q1 = tr.quat[k], tr.quat[k + 1]
            cos = np.clip(
                np.sum(q0 * q1, axis=1) / (np.linalg.norm(q0, axis=1) * np.linalg.norm(q1, axis=1)), -1, 1
            )
            phi = np.arccos(cos)
            omega = np.where(phi < math.pi - 1e-6, 4 * np.tan(phi / 2) / dt, np.inf)
            dbend = np.abs(tr.bend[k + 1] - tr.bend[k]) / dt
            lengths = np.array([gg.length_m for gg in tr.robot.grippers])
            bend_v = dbend * (lengths / SEGMENTS) * (SEGMENTS // 2) * self.pad_lever
            gi = np.where(own, g, 0)
            extra = wsum * reach[gi] + dloc[gi] + omega[gi] * self.gripper_reach[gi]
            extra = extra + np.where(self.is_pad, bend_v[gi], 0.0)
            v = v + np.where(own, extra, 0.0)
        if common:
            v = v + abs(float(tr.carriage[k + 1] - tr.carriage[k])) / dt
        return v


@dataclass(frozen=True, eq=False)
class _FramePlan:
    """Which frame each box is modelled in, worked out once, so that an instant's frames are a few
    matrix products (the same as ``core.motion.trajectory.frames_of``, which builds them by name)."""

    links: np.ndarray  # (6,) box index of A1..A6
    base: np.ndarray  # box indices on the base frame
    beam: int
    mast: tuple[int, ...]  # per gripper
    #: per gripper: (box index, parent box index or -1 for the contact frame, offset, length)
    segments: tuple[tuple[tuple[int, int, float, float], ...], ...]
    flange: np.ndarray  # (4, 4) the flange in the A6 link frame

    @classmethod
    def of(cls, traj: Trajectory, names: tuple[str, ...]) -> _FramePlan:
        robot, geom = traj.robot, traj.geom
        at = {n: k for k, n in enumerate(names)}
        segs = []
        for g in robot.grippers:
            segs.append(
                tuple(
                    (at[sg.box.name], -1 if sg.parent is None else at[sg.parent], sg.offset, sg.length)
                    for sg in pad_segments(g.id, g.length_m, g.width_m)
                )
            )
        flange = np.eye(4)
        flange[:3, 3] = geom.joints_zero()["flange"]
        return cls(
            np.array([at[b.name] for _, b in link_boxes(robot, geom)]),
            np.array([at[b.name] for b in base_boxes(robot)], int),
            at[beam_box(robot).name],
            tuple(at[mast_box(g.id).name] for g in robot.grippers),
            tuple(segs),
            flange,
        )

    def frames(self, traj: Trajectory, t: float) -> np.ndarray:
        """(P, 4, 4) every box's frame at ``t`` (world)."""
        s = traj.state(t)
        out = np.empty((_count(self), 4, 4))
        base = traj.robot.base_matrix(s.carriage_m)
        links = base @ np.array(chain(traj.geom, s.q))
        out[self.links] = links
        out[self.base] = base
        flange = links[5] @ self.flange
        out[self.beam] = flange * np.array([1.0, s.spread_m / BEAM_HALF_M, 1.0, 1.0])[None, :]
        for i, segs in enumerate(self.segments):
            local = np.eye(4)
            local[:3, :3] = rotation_of(s.quat[i])
            local[:3, 3] = s.loc[i]
            contact = flange @ local
            out[self.mast[i]] = contact
            bend = float(s.bend[i])
            for box, parent, offset, length in segs:
                if parent < 0:
                    out[box] = contact
                    continue
                c, sn = math.cos(bend * length), math.sin(bend * length)
                m = np.array([[c, 0, sn, offset], [0, 1, 0, 0], [-sn, 0, c, 0], [0, 0, 0, 1.0]])
                out[box] = out[parent] @ m
        return out


def _count(plan: _FramePlan) -> int:
    return len(plan.links) + len(plan.base) + 1 + len(plan.mast) + sum(len(s) for s in plan.segments)


@dataclass(frozen=True, eq=False)
class Poses:
    """Boxes at many instants: centres (n, P, 3), axes (n, P, 3, 3) with unit columns, half extents
    (n, P, 3); a fixed side has n = 1 (it broadcasts)."""

    centre: np.ndarray
    axes: np.ndarray
    half: np.ndarray

    @classmethod
    def of(cls, lo: np.ndarray, hi: np.ndarray, frames: np.ndarray) -> Poses:
        """Boxes ``lo``..``hi`` (P, 3) in ``frames`` (n, P, 4, 4; a frame may scale its axes)."""
        cols = frames[..., :3, :3]
        centre = np.einsum("npij,pj->npi", cols, (lo + hi) / 2) + frames[..., :3, 3]
        scale = np.linalg.norm(cols, axis=-2)  # (n, P, 3)
        return cls(centre, cols / scale[..., None, :], (hi - lo) / 2 * scale)

    @property
    def radius(self) -> np.ndarray:
        return np.linalg.norm(self.half, axis=-1)

    def boxes(self, n: np.ndarray, p: np.ndarray) -> Boxes:
        """The boxes (instant n[k], primitive p[k]) as one flat :class:`Boxes`."""
        n = np.minimum(n, len(self.centre) - 1)  # a fixed side: its one instant
        return Boxes(self.centre[n, p], self.axes[n, p], self.half[n, p])


def _rot(axis: str, q: np.ndarray) -> np.ndarray:
    """(n, 3, 3) turns about a coordinate axis (``core.motion.kinematics.rot`` for many angles)."""
    c, s = np.cos(q), np.sin(q)
    o, z = np.ones_like(q), np.zeros_like(q)
    if axis == "x":
        rows = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == "y":
        rows = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        rows = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def _rotations(quat: np.ndarray) -> np.ndarray:
    """(n, 3, 3) of quaternions (n, 4) w, x, y, z, normalised first (``core.motion.rig.rotation_of``)."""
    w, x, y, z = np.moveaxis(quat / np.linalg.norm(quat, axis=-1, keepdims=True), -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def states(traj: Trajectory, t: np.ndarray):
    """The channels at every instant of ``t`` (n,): :meth:`Trajectory.state` for many instants
    (linear between keys, held outside them); carriage (n,), q (n, 6), loc, quat, spread, bend."""
    times = traj.times
    t = np.asarray(t, float)
    if len(times) == 1:
        k, u = np.zeros(len(t), int), np.zeros(len(t))
    else:
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        u = np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)
    j = np.minimum(k + 1, len(times) - 1)

    def lerp(a: np.ndarray) -> np.ndarray:
        uu = u.reshape((-1,) + (1,) * (a.ndim - 1))
        return (1 - uu) * a[k] + uu * a[j]

    return (
        lerp(traj.carriage),
        lerp(traj.q),
        lerp(traj.loc),
        lerp(traj.quat),
        lerp(traj.spread),
        lerp(traj.bend),
    )


def frames_at(bodies: RobotBodies, t: np.ndarray) -> np.ndarray:
    """(n, P, 4, 4) every box's frame at every instant of ``t``: :meth:`_FramePlan.frames` with the
    instants as one more array axis (one numpy call per joint and pad segment, not per instant)."""
    traj, plan = bodies.traj, bodies._plan
    carriage, q, loc, quat, spread, bend = states(traj, t)
    n = len(t)
    base = np.broadcast_to(traj.robot.base_matrix(0.0), (n, 4, 4)).copy()
    robot = traj.robot
    base[:, :3, 3] += np.outer(carriage, robot.axis_dir)
    pivots = joint_pivots(traj.geom)
    m = base
    links = np.empty((n, 6, 4, 4))
    for i, (axis, p) in enumerate(zip(AXES, pivots, strict=True)):
        tr = np.zeros((n, 4, 4))
        r = _rot(axis, q[:, i])
        tr[:, :3, :3] = r
        tr[:, :3, 3] = p - r @ p
        tr[:, 3, 3] = 1.0
        m = m @ tr
        links[:, i] = m
    out = np.empty((n, _count(plan), 4, 4))
    out[:, plan.links] = links
    out[:, plan.base] = base[:, None]
    flange = links[:, 5] @ plan.flange
    scale = np.ones((n, 4))
    scale[:, 1] = spread / BEAM_HALF_M
    out[:, plan.beam] = flange * scale[:, None, :]
    for g, segs in enumerate(plan.segments):
        local = np.zeros((n, 4, 4))
        local[:, :3, :3] = _rotations(quat[:, g])
        local[:, :3, 3] = loc[:, g]
        local[:, 3, 3] = 1.0
        contact = flange @ local
        out[:, plan.mast[g]] = contact
        for box, parent, offset, length in segs:
            if parent < 0:
                out[:, box] = contact
                continue
            a = bend[:, g] * length
            c, s = np.cos(a), np.sin(a)
            seg = np.zeros((n, 4, 4))
            seg[:, 0, 0], seg[:, 0, 2], seg[:, 0, 3] = c, s, offset
            seg[:, 1, 1] = 1.0
            seg[:, 2, 0], seg[:, 2, 2] = -s, c
            seg[:, 3, 3] = 1.0
            out[:, box] = out[:, parent] @ seg
    return out


def poses_at(bodies: RobotBodies, t: np.ndarray) -> Poses:
    """Every box of the robot at every instant of ``t`` (world)."""
    return Poses.of(bodies.lo, bodies.hi, frames_at(bodies, np.asarray(t, float)))


def segment_speeds(bodies: RobotBodies, common: bool = True) -> np.ndarray:
    """(K - 1, P) :meth:`RobotBodies.speeds` of every segment, computed once."""
    k = max(len(bodies.traj.times) - 1, 0)
    if k == 0:
        return np.zeros((0, len(bodies.names)))
    return np.array([bodies.speeds_cached(i, common) for i in range(k)])
