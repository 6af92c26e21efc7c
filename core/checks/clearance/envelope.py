"""The carried ply as a body of the clearance check: a box per holding gripper, fixed in its contact
frame, from the lift (the pick's end) to the hover over the drop (the descent, where the ply is meant to
touch the mould, begins); against the tool only until the approach to its own drop begins (the
transport's highest point). docs/safety.md, *The carried ply's envelope*.

Each box is the axis-aligned hull, in the gripper's contact frame at the grip instant, of the ply's flat
pattern as it lies on the table (the pads hold it there by vacuum: from then on the held cloth moves
rigidly with them), grown on every side by an allowance:

* the sag: free cloth hangs at most ``s`` = the cell's ``max_sag_mm`` below its pads (the simulation
  fails a ply that sags more; the analysis drops options predicted past it, core.drape.sag). A hanging
  strip also pulls in towards its clamp by at most its drop (∫(1 − cos θ) ≤ ∫ sin θ), so a free point
  lies within √2·s of where the rigidly held flat pattern would put it, whatever the frame's tilt;
* a team ply (grippers of both robots): the other robot's pads move relative to this gripper by at most
  δ (certified over the whole carry, :func:`relative_drift`); the cloth they hold is then within δ of its
  place in this frame, and a span that closes by δ loops down by at most √(ℓ·δ) (ℓ the pattern's
  diagonal: the ellipse of an inextensible strip of length ℓ whose ends come δ closer).

A point of a box at distance r from the contact origin moves at most as fast as a gripper box of reach r
(:func:`attached_speeds`, the bound of :meth:`.bodies.RobotBodies.speeds` with r for the box's reach).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...motion.layout import Layout
from ...motion.rig import mast_box
from ...motion.timeline import CLEAR_S, PlyEvents
from .bodies import Poses, RobotBodies, frames_at

#: a team's drift is certified on sub-steps this much apart at most, in m of possible relative motion
DRIFT_STEP_M = 0.005
#: a sample of a team's drift bounds the points this far beyond the pattern's reach (m)
DRIFT_CAP_M = 0.5


@dataclass(frozen=True)
class Carry:
    """One ply held between its lift and the hover over its drop, by these (robot, gripper) pairs."""

    ply: str
    robots: tuple[str, ...]
    holders: tuple[tuple[str, str], ...]
    grip_s: float  # the pads hold the flat pattern here (key time)
    start_s: float  # lift: the pick has ended
    end_s: float  # over: the descent onto the drop begins
    #: the approach to its own drop begins (the transport's highest point, half way from clearing the
    #: table to the hover): from here on the ply closes in on the mould it is meant to touch
    approach_s: float = math.inf

    @property
    def name(self) -> str:
        return f"{self.ply}@{'+'.join(self.robots)}"


def key_time(t: float, spf: float) -> float:
    """The time of the frame a waypoint at ``t`` is keyed at (``core.motion.trajectory``)."""
    return round(t / spf) * spf


def carries(events: dict[str, PlyEvents], bodies: dict[str, RobotBodies], spf: float) -> list[Carry]:
    """Every ply's carry: held by its pick's grippers (those of robots in the check) from lift to over."""
    out = []
    for ply, e in sorted(events.items()):
        holders = tuple(
            (r, g) for r in e.robots if r in bodies for g in e.grippers if g in bodies[r].traj.gripper_ids
        )
        t0, t1 = key_time(e.lift, spf), key_time(e.over, spf)
        clear = e.place_start + min(CLEAR_S, 0.3 * (e.over - e.place_start))  # timeline._transport
        mid = key_time(0.5 * (clear + e.over), spf)
        if holders and t1 > t0:
            out.append(Carry(ply, tuple(e.robots), holders, key_time(e.grip, spf), t0, t1, min(mid, t1)))
    return out


def contact_frames(bodies: RobotBodies, gripper: str, t: np.ndarray) -> np.ndarray:
    """(n, 4, 4) a gripper's contact frame (world) at every instant of ``t`` (its mast's frame)."""
    k = bodies.names.index(mast_box(gripper).name)
    return frames_at(bodies, np.asarray(t, float))[:, k]


def attached_speeds(bodies: RobotBodies, gripper: str, reach: float) -> np.ndarray:
    """(K - 1,) per segment, a bound of the speed (m/s) of any point fixed in ``gripper``'s contact frame
    within ``reach`` of its origin: the flange's speed (the gripper boxes' levers and the carriage), the
    flange's turn times the point's reach from it, the contact frame's own rate in the flange (its
    location's, and its orientation's times the reach)."""
    tr = bodies.traj
    if len(tr.times) < 2:
        return np.zeros(0)
    g = tr.gripper_ids.index(gripper)
    mast = bodies.names.index(mast_box(gripper).name)
    dt = np.diff(tr.times)
    qdot = np.abs(np.diff(tr.q, axis=0)) / dt[:, None]
    wsum = qdot.sum(axis=1)
    loc_r = np.maximum(np.linalg.norm(tr.loc[:-1, g], axis=1), np.linalg.norm(tr.loc[1:, g], axis=1))
    dloc = np.linalg.norm(np.diff(tr.loc[:, g], axis=0), axis=1) / dt
    q0, q1 = tr.quat[:-1, g], tr.quat[1:, g]
    cos = np.clip(np.sum(q0 * q1, axis=1) / (np.linalg.norm(q0, axis=1) * np.linalg.norm(q1, axis=1)), -1, 1)
    phi = np.arccos(cos)
    omega = np.where(phi < math.pi - 1e-6, 4 * np.tan(phi / 2) / dt, np.inf)
    carriage = np.abs(np.diff(tr.carriage)) / dt
    return qdot @ bodies.levers[mast] + wsum * (loc_r + reach) + dloc + omega * reach + carriage


def relative_drift(
    bodies: dict[str, RobotBodies], carry: Carry, a: tuple[str, str], b: tuple[str, str], box: np.ndarray
) -> float:
    """A bound of how far a point of ``box`` (2, 3: lo, hi in ``b``'s contact frame at the grip), held by
    ``b``, moves relative to ``a``'s contact frame over the carry: exact at instants whose spacing keeps
    the possible change between two of them below :data:`DRIFT_STEP_M`, and between two instants at most
    the mean of their values plus half the change (the displacement is affine in the point, so the box's
    corners hold its maximum; its rate is at most the speed of the point held by ``b`` plus the speed of
    the point of ``a``'s frame it passes)."""
    ra, ga = a
    rb, gb = b
    corners = np.array([[x, y, z] for x in box[:, 0] for y in box[:, 1] for z in box[:, 2]])
    reach_b = float(np.linalg.norm(corners, axis=1).max())
    ta, tb = bodies[ra].traj.times, bodies[rb].traj.times
    grid = np.unique(np.concatenate([ta, tb, [carry.grip_s, carry.start_s, carry.end_s]]))
    grid = grid[(grid >= carry.start_s) & (grid <= carry.end_s)]
    fa = contact_frames(bodies[ra], ga, np.array([carry.grip_s]))[0]
    fb = contact_frames(bodies[rb], gb, np.array([carry.grip_s]))[0]
    rest = (np.linalg.inv(fa) @ fb)[:3]  # b's frame in a's at the grip
    rest_pts = corners @ rest[:, :3].T + rest[:, 3]
    reach_a = float(np.linalg.norm(rest_pts, axis=1).max()) + DRIFT_CAP_M
    va, vb = attached_speeds(bodies[ra], ga, reach_a), attached_speeds(bodies[rb], gb, reach_b)

    def rate(t: np.ndarray, traj, v) -> np.ndarray:
        if not len(v):
            return np.zeros(len(t))
        k = np.clip(np.searchsorted(traj.times, t, side="right") - 1, 0, len(v) - 1)
        held = (t < traj.times[0]) | (t >= traj.times[-1])
        return np.where(held, 0.0, v[k])

    starts = grid[:-1]
    s = rate(starts, bodies[ra].traj, va) + rate(starts, bodies[rb].traj, vb)
    steps = np.maximum(np.ceil(np.diff(grid) * s / DRIFT_STEP_M).astype(int), 1)
    t = np.concatenate(
        [grid[:1]]
        + [np.linspace(x, y, k + 1)[1:] for x, y, k in zip(grid[:-1], grid[1:], steps, strict=True)]
    )
    ma = np.linalg.inv(contact_frames(bodies[ra], ga, t))
    mb = contact_frames(bodies[rb], gb, t)
    rel = (ma @ mb)[:, :3]  # (n, 3, 4)
    now = np.einsum("nij,cj->nci", rel[:, :, :3], corners) + rel[:, None, :, 3]
    d = np.linalg.norm(now - rest_pts[None], axis=2).max(axis=1)
    if d.max() > DRIFT_CAP_M:
        return math.inf  # beyond the reach the rate was bounded for: no bound
    seg_rate = rate(t[:-1], bodies[ra].traj, va) + rate(t[:-1], bodies[rb].traj, vb)
    return float(max(d.max(), ((d[:-1] + d[1:] + seg_rate * np.diff(t)) / 2).max(initial=0.0)))


@dataclass(frozen=True, eq=False)
class Envelope:
    """The carried ply as a side of the check: one box per holder, in its contact frame."""

    carry: Carry
    bodies: dict[str, RobotBodies]
    holders: tuple[tuple[str, str], ...]
    lo: np.ndarray  # (H, 3)
    hi: np.ndarray
    reach: np.ndarray  # (H,) bound of |p - contact origin| over each box
    allowance: np.ndarray  # (H,) m the pattern's hull was grown by
    drift: float  # m, the team's certified relative drift (0 for one robot)
    _table: list = field(default_factory=list, repr=False)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(f"{self.carry.ply}@{g}" for _r, g in self.holders)

    @property
    def keys(self) -> np.ndarray:
        return np.unique(
            np.concatenate([self.bodies[r].traj.times for r in self.carry.robots if r in self.bodies])
        )

    def poses(self, t: np.ndarray) -> Poses:
        frames = np.stack([contact_frames(self.bodies[r], g, t) for r, g in self.holders], axis=1)
        return Poses.of(self.lo, self.hi, frames)

    def speeds(self, a: np.ndarray) -> np.ndarray:
        if not self._table:
            self._table.extend(
                attached_speeds(self.bodies[r], g, float(rr))
                for (r, g), rr in zip(self.holders, self.reach, strict=True)
            )
        out = np.zeros((len(a), len(self.holders)))
        for h, (r, _g) in enumerate(self.holders):
            times, v = self.bodies[r].traj.times, self._table[h]
            if not len(v):
                continue
            k = np.clip(np.searchsorted(times, a, side="right") - 1, 0, len(v) - 1)
            held = (a < times[0]) | (a >= times[-1])
            out[:, h] = np.where(held, 0.0, v[k])
        return out

    @classmethod
    def of(cls, layout: Layout, carry: Carry, bodies: dict[str, RobotBodies], sag_m: float) -> Envelope:
        ply = layout.ply(carry.ply)
        return cls.build(ply.flat, ply.thickness_m, carry, bodies, sag_m)

    @classmethod
    def build(
        cls, flat: np.ndarray, thickness_m: float, carry: Carry, bodies: dict[str, RobotBodies], sag_m: float
    ) -> Envelope:
        """The envelope of a ply lying ``flat`` (N, 3 world m) on the table at the grip instant."""
        boxes = []
        for r, g in carry.holders:
            frame = contact_frames(bodies[r], g, np.array([carry.grip_s]))[0]
            pts = (flat - frame[:3, 3]) @ frame[:3, :3]
            boxes.append(np.array([pts.min(axis=0), pts.max(axis=0) + [0, 0, thickness_m]]))
        # two or more holders (a team, or a pair of one robot whose bar may change its spread)
        multi = len(carry.holders) > 1
        drift = 0.0
        if multi:
            drift = max(
                relative_drift(bodies, carry, a, b, boxes[j])
                for i, a in enumerate(carry.holders)
                for j, b in enumerate(carry.holders)
                if i != j
            )
        diag = float(max(np.linalg.norm(b[1, :2] - b[0, :2]) for b in boxes))
        grow = math.sqrt(2) * sag_m + (drift + math.sqrt(diag * drift) if multi else 0.0)
        lo = np.array([b[0] - grow for b in boxes])
        hi = np.array([b[1] + grow for b in boxes])
        corners = np.stack([np.maximum(np.abs(lo), np.abs(hi))], axis=0)[0]
        reach = np.linalg.norm(corners, axis=1)
        return cls(carry, bodies, carry.holders, lo, hi, reach, np.full(len(boxes), grow), drift)
