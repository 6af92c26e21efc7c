"""The space each robot action needs over its time, from the cell's geometry (issue 9).

A robot's arm is modelled as straight links from its shoulder (above the carriage on its rail) to each
of its gripper points, thickened by :data:`ARM_RADIUS_MM`, and by the held ply's reach
(``Option.payload_mm``) while it carries one. Per ply, option and robot the cycle has four phases:

* ``hold`` — pick at the table and hold the ply until the place starts: shoulder at the table position,
  grippers at the grip points on the table;
* ``transport`` — carriage table → drop, grippers grip points → drop points (the first
  ``Option.transport_s`` of the place);
* ``drape`` — the rest of the place: shoulder abreast of the drop, grippers at the drop points;
* ``return`` — carriage back to the table, arm retracting from the drop points to the shoulder.

Each phase's *envelopes*: the moving phases are cut into :data:`SEGMENTS` equal time segments, and each
segment's envelope is the box around every position of the links during it (the links move linearly
between their end positions, so the box of the segment's end positions holds them; thickened by the
radius and a margin for the planners' 10 ms rounding).
Two phases of different robots whose envelopes are closer than ``safety_distance_mm`` conflict and may
not overlap in time (when the rule is enforced, :func:`enforced`): :func:`phase_conflicts` gives the planners these pairs (conservative: boxes).
:func:`workspace_violations` checks a finished schedule independently: it moves the links along the
schedule in time and measures the distance between the two robots' links directly.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from ..model.instance import Instance, Option, Region
from ..model.kinds import ActionKind
from ..model.schedule import EPS, Schedule
from .phases import Phase, PhaseKey, segments
from .rig_envelopes import pair_gap, rig_envelopes

ARM_RADIUS_MM = 150.0  # wrist, gripper and link thickness around the straight links
MOTION_MARGIN_MM = 25.0  # what the links move in the planners' 10 ms rounding of a segment boundary
SAMPLE_S = 0.05  # time step of the independent check


def _points(option: Option, robot: str, which: str) -> np.ndarray:
    poses = option.grips if which == "grips" else option.drops
    pts = [p["position_mm"] for p in option.poses_of(robot, poses)]
    return np.asarray(pts, dtype=float).reshape(-1, 3)


def enforced(instance: Instance) -> bool:
    """Whether planners must respect the workspace rule: asked for (``Instance.workspace_model``,
    ``plyteam plan --workspace-model``) and the geometry is there."""
    return instance.workspace_model and modelled(instance)


def modelled(instance: Instance) -> bool:
    """Whether the instance carries the geometry the workspace model needs (rails, poses, transport)."""
    if not instance.rails or not instance.table_axis_mm or len(instance.robots) < 2:
        return False
    return all(
        o.transport_s is not None
        and o.axis_mm
        and len(_points(o, o.robots[0], "grips"))
        and len(_points(o, o.robots[0], "drops"))
        for opts in instance.options
        for o in opts
    )


@dataclass(frozen=True)
class Links:
    """Shoulder and gripper points of one robot at the two ends of a phase (start, end)."""

    shoulder: tuple[np.ndarray, np.ndarray]
    grippers: tuple[np.ndarray, np.ndarray]  # (k, 3) each
    radius: float


def links(instance: Instance, ply: str, option: int, robot: str, phase: Phase) -> Links:
    opt = instance.option(ply, option)
    rail = instance.rail_of(robot)
    assert rail is not None
    s_table = np.asarray(rail.shoulder(instance.table_axis_of(robot)))
    s_drop = np.asarray(rail.shoulder(opt.axis_of(robot)))
    grips, drops = _points(opt, robot, "grips"), _points(opt, robot, "drops")
    carry = ARM_RADIUS_MM + opt.payload_mm
    if phase is Phase.HOLD:
        return Links((s_table, s_table), (grips, grips), carry)
    if phase is Phase.TRANSPORT:
        return Links((s_table, s_drop), (grips, drops), carry)
    if phase is Phase.DRAPE:
        return Links((s_drop, s_drop), (drops, drops), carry)
    home = np.repeat(s_table[None, :], len(drops), axis=0)
    return Links((s_drop, s_table), (drops, home), ARM_RADIUS_MM)


def envelope(lk: Links, k: int = 0, n: int = 1) -> Region:
    """Box around the links during the ``k``-th of ``n`` equal time segments of the phase."""
    s0, s1 = lk.shoulder
    g0, g1 = lk.grippers
    u0, u1 = k / n, (k + 1) / n
    pts = np.vstack([s0 + (s1 - s0) * u0, s0 + (s1 - s0) * u1, g0 + (g1 - g0) * u0, g0 + (g1 - g0) * u1])
    pad = lk.radius + MOTION_MARGIN_MM
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    return Region(tuple(map(float, lo)), tuple(map(float, hi)))


def envelopes(instance: Instance) -> dict[PhaseKey, Region]:
    """Every phase segment's envelope (empty if the instance lacks the geometry): the hull of the rig's
    bodies over the segment where the instance names its plybook and cell (:mod:`.rig_envelopes`), else
    the box around the straight links."""
    if not modelled(instance):
        return {}
    rig = rig_envelopes(instance)
    if rig is not None:
        return {k: v.hull for k, v in rig.items()}
    return straight_envelopes(instance)


def straight_envelopes(instance: Instance) -> dict[PhaseKey, Region]:
    """Every phase segment's box around the straight, thickened links (:func:`links`)."""
    out: dict[PhaseKey, Region] = {}
    for ply, opts in zip(instance.plies, instance.options, strict=True):
        for o in opts:
            for r in o.robots:
                for ph in Phase:
                    lk = links(instance, ply, o.index, r, ph)
                    for k in range(segments(ph)):
                        out[ply, o.index, r, ph, k] = envelope(lk, k, segments(ph))
    return out


def phase_conflicts(
    instance: Instance, allowed: set[tuple[str, int]] | None = None
) -> list[tuple[PhaseKey, PhaseKey]]:
    """Phase pairs of different plies and robots whose envelopes are closer than the safety distance.

    Options using every robot (teams in a two-robot cell) leave nobody to conflict with and are skipped.
    ``allowed``: only (ply, option) pairs in it. With the rig's bodies (:mod:`.rig_envelopes`) two
    segments whose hulls come that close conflict only if two of their bodies' boxes do.
    """
    if not modelled(instance):
        return []
    rig = rig_envelopes(instance)
    env = {k: v.hull for k, v in rig.items()} if rig is not None else straight_envelopes(instance)
    keys = [
        k
        for k in env
        if (allowed is None or (k[0], k[1]) in allowed)
        and len(instance.option(k[0], k[1]).robots) < len(instance.robots)
    ]
    if not keys:
        return []
    lo = np.array([env[k].lo for k in keys])
    hi = np.array([env[k].hi for k in keys])
    robot = np.array([k[2] for k in keys])
    ply = np.array([k[0] for k in keys])
    out: list[tuple[PhaseKey, PhaseKey]] = []
    d_safe = instance.safety_distance_mm
    for i, k in enumerate(keys):
        j = np.arange(i + 1, len(keys))
        j = j[(robot[j] != robot[i]) & (ply[j] != ply[i])]
        if not len(j):
            continue
        gap = np.maximum(0.0, np.maximum(lo[j], lo[i]) - np.minimum(hi[j], hi[i]))
        dist = np.sqrt((gap * gap).sum(axis=1))
        near = j[(dist < d_safe) | (dist <= 0.0)]
        if rig is not None:
            near = [m for m in near if _close(pair_gap(rig[k], rig[keys[m]], d_safe), d_safe)]
        out += [(k, keys[m]) for m in near]
    return out


def _close(dist: float, d_safe: float) -> bool:
    """Two envelopes this far apart (mm) conflict: closer than the safety distance, or touching."""
    return dist < d_safe or dist <= 0.0


def extra_pairs(
    instance: Instance, allowed: set[tuple[str, int]] | None = None
) -> list[tuple[PhaseKey, PhaseKey]]:
    """``Instance.phase_conflicts`` as phase-key pairs: every option of both plies (``allowed`` only),
    every pair of different robots of them, every segment of both phases."""
    out: list[tuple[PhaseKey, PhaseKey]] = []
    for c in instance.phase_conflicts:
        pa, pb = Phase(c.phase_a), Phase(c.phase_b)
        for oa in instance.options_of(c.a):
            if allowed is not None and (c.a, oa.index) not in allowed:
                continue
            for ob in instance.options_of(c.b):
                if allowed is not None and (c.b, ob.index) not in allowed:
                    continue
                for ra in oa.robots:
                    for rb in ob.robots:
                        if ra == rb:
                            continue
                        out += [
                            ((c.a, oa.index, ra, pa, i), (c.b, ob.index, rb, pb, j))
                            for i in range(segments(pa))
                            for j in range(segments(pb))
                        ]
    return out


def planned_pairs(
    instance: Instance, allowed: set[tuple[str, int]] | None = None
) -> list[tuple[PhaseKey, PhaseKey]]:
    """Every phase pair the planners keep apart: the workspace rule's (when enforced) and the extra
    phase conflicts (always)."""
    return (phase_conflicts(instance, allowed) if enforced(instance) else []) + extra_pairs(instance, allowed)


@dataclass(frozen=True)
class TimedPhase:
    """When one robot is in one phase of one ply, read from a schedule (no geometry needed)."""

    robot: str
    ply: str
    phase: Phase
    start: float
    end: float


def timed_phases(instance: Instance, schedule: Schedule, robot: str) -> list[TimedPhase]:
    """The robot's phases in the schedule, split as the planners split them (Job.phase): hold from the
    pick's start to the place's, transport for ``Option.transport_s`` (the whole place if unknown),
    drape to the return's start (waiting at the tool too), return."""
    lane = [a for a in schedule.lane(robot) if a.ply is not None and a.option is not None]
    places = {a.ply: a for a in lane if a.kind is ActionKind.PLACE}
    returns = {a.ply: a for a in lane if a.kind is ActionKind.RETURN}
    out: list[TimedPhase] = []
    for a in lane:
        opt = instance.option(a.ply, a.option)
        if a.kind is ActionKind.PICK:
            place = places.get(a.ply)
            out.append(TimedPhase(robot, a.ply, Phase.HOLD, a.start_s, place.start_s if place else a.end_s))
        elif a.kind is ActionKind.PLACE:
            mid = a.end_s if opt.transport_s is None else min(a.end_s, a.start_s + opt.transport_s)
            out.append(TimedPhase(robot, a.ply, Phase.TRANSPORT, a.start_s, mid))
            ret = returns.get(a.ply)
            end = max(a.end_s, ret.start_s) if ret is not None else a.end_s
            out.append(TimedPhase(robot, a.ply, Phase.DRAPE, mid, end))
        else:
            out.append(TimedPhase(robot, a.ply, Phase.RETURN, a.start_s, a.end_s))
    return out


#: the planners' 10 ms rounding (CP-SAT ticks): a real phase may start up to one tick before the model's
#: segment (the transport's real end, hence the drape's start, lies inside its rounded-up slot)
ROUNDING_S = 0.0101


def extra_violations(instance: Instance, schedule: Schedule) -> list[str]:
    """Where two robots are in phases an extra phase conflict keeps apart, at the same time (overlaps
    within the planners' rounding, :data:`ROUNDING_S`, are not counted)."""
    if not instance.phase_conflicts:
        return []
    wanted = {c.key() for c in instance.phase_conflicts}
    out = []
    for ra, rb in combinations(instance.robots, 2):
        lane_b = timed_phases(instance, schedule, rb)
        for x in timed_phases(instance, schedule, ra):
            for y in lane_b:
                if x.ply == y.ply or min(x.end, y.end) - max(x.start, y.start) <= ROUNDING_S:
                    continue
                key = tuple(sorted([(x.ply, str(x.phase)), (y.ply, str(y.phase))]))
                if key in wanted:
                    out.append(
                        f"verified: {ra} {x.phase} {x.ply} ({x.start:.2f}-{x.end:.2f}s) overlaps {rb} "
                        f"{y.phase} {y.ply} ({y.start:.2f}-{y.end:.2f}s), a pair the motion check saw collide"
                    )
    return out


# ------------------------------------------------------------------------------------ the independent check


def _seg_dist(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Distance between segments p0-p1 and q0-q1, vectorised over the leading axis (n, 3)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = (d1 * d1).sum(-1)
    e = (d2 * d2).sum(-1)
    f = (d2 * r).sum(-1)
    c = (d1 * r).sum(-1)
    b = (d1 * d2).sum(-1)
    denom = a * e - b * b
    s = np.where(denom > 1e-12, np.clip((b * f - c * e) / np.where(denom > 1e-12, denom, 1), 0, 1), 0.0)
    t = np.where(e > 1e-12, (b * s + f) / np.where(e > 1e-12, e, 1), 0.0)
    s = np.where(t < 0, np.where(a > 1e-12, np.clip(-c / np.where(a > 1e-12, a, 1), 0, 1), 0.0), s)
    s = np.where(t > 1, np.where(a > 1e-12, np.clip((b - c) / np.where(a > 1e-12, a, 1), 0, 1), 0.0), s)
    t = np.clip(t, 0, 1)
    diff = (p0 + d1 * s[:, None]) - (q0 + d2 * t[:, None])
    return np.sqrt((diff * diff).sum(-1))


@dataclass(frozen=True)
class _Span:
    """One robot's links during [start, end]: linear between the phase's end positions."""

    start: float
    end: float
    links: Links
    what: str

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shoulders (n, 3) and gripper points (n, k, 3) at times ``t`` (n,)."""
        u = np.clip((t - self.start) / max(self.end - self.start, EPS), 0, 1)[:, None]
        s0, s1 = self.links.shoulder
        g0, g1 = self.links.grippers
        return s0 + (s1 - s0) * u, g0[None] + (g1 - g0)[None] * u[:, :, None]


def _spans(instance: Instance, schedule: Schedule, robot: str) -> list[_Span]:
    """The robot's phases in the schedule, read from its actions (not from any planner's model)."""
    lane = [a for a in schedule.lane(robot) if a.ply is not None and a.option is not None]
    out: list[_Span] = []
    places = {(a.ply, a.option): a for a in lane if a.kind is ActionKind.PLACE}
    returns = {(a.ply, a.option): a for a in lane if a.kind is ActionKind.RETURN}
    for a in lane:
        opt = instance.option(a.ply, a.option)
        if len(opt.robots) >= len(instance.robots):
            continue  # a team of every robot: no other robot to meet
        key = (a.ply, a.option, robot)
        if a.kind is ActionKind.PICK:
            place = places.get((a.ply, a.option))
            end = place.start_s if place is not None else a.end_s
            out.append(_Span(a.start_s, end, links(instance, *key, Phase.HOLD), f"picks/holds {a.ply}"))
        elif a.kind is ActionKind.PLACE:
            mid = min(a.end_s, a.start_s + (opt.transport_s or 0.0))
            out.append(_Span(a.start_s, mid, links(instance, *key, Phase.TRANSPORT), f"carries {a.ply}"))
            ret = returns.get((a.ply, a.option))
            end = max(a.end_s, ret.start_s) if ret is not None else a.end_s  # waiting at the tool too
            out.append(_Span(mid, end, links(instance, *key, Phase.DRAPE), f"drapes {a.ply}"))
        else:
            out.append(
                _Span(a.start_s, a.end_s, links(instance, *key, Phase.RETURN), f"returns from {a.ply}")
            )
    return out


def _clearance(sa: _Span, sb: _Span, t: np.ndarray) -> np.ndarray:
    """Least distance between the two robots' thickened links at times ``t``."""
    shoulder_a, grip_a = sa.at(t)
    shoulder_b, grip_b = sb.at(t)
    best = np.full(len(t), np.inf)
    for i in range(grip_a.shape[1]):
        for j in range(grip_b.shape[1]):
            best = np.minimum(best, _seg_dist(shoulder_a, grip_a[:, i], shoulder_b, grip_b[:, j]))
    return best - sa.links.radius - sb.links.radius


def workspace_violations(instance: Instance, schedule: Schedule) -> list[str]:
    """Where the two robots' arms (with what they carry) come closer than the safety distance.

    Independent of the planners: positions come from the schedule's actions and the cell geometry,
    sampled every :data:`SAMPLE_S` (and at every phase boundary). One line per pair of phases. With the
    rig's bodies (:mod:`.rig_envelopes`) the arms are those bodies: :func:`_rig_violations`.
    """
    if not modelled(instance):
        return []
    rig = rig_envelopes(instance)
    if rig is not None:
        return _rig_violations(instance, schedule, rig)
    out = []
    for ra, rb in combinations(instance.robots, 2):
        spans_b = _spans(instance, schedule, rb)
        for sa in _spans(instance, schedule, ra):
            for sb in spans_b:
                lo, hi = max(sa.start, sb.start), min(sa.end, sb.end)
                if hi - lo <= EPS:
                    continue
                t = np.append(np.arange(lo + EPS, hi, SAMPLE_S), hi - EPS)
                gap = _clearance(sa, sb, t)
                bad = gap < instance.safety_distance_mm - 1e-6
                if bad.any():
                    k = int(np.argmin(gap))
                    out.append(
                        f"workspace: {ra} {sa.what} while {rb} {sb.what} ({t[bad][0]:.2f}-{t[bad][-1]:.2f}s), "
                        f"arms {max(0.0, gap[k]):.0f} mm apart at {t[k]:.2f}s "
                        f"(safety {instance.safety_distance_mm:.0f} mm)"
                    )
    return out


def _segments_of(p: TimedPhase) -> list[tuple[int, float, float]]:
    """A timed phase's segments as the planners cut it: equal shares of its time."""
    n = segments(p.phase)
    return [
        (k, p.start + (p.end - p.start) * k / n, p.start + (p.end - p.start) * (k + 1) / n) for k in range(n)
    ]


def _rig_violations(instance: Instance, schedule: Schedule, rig: dict) -> list[str]:
    """Where two robots' phase segments overlap in time (beyond the planners' rounding,
    :data:`ROUNDING_S`) while their rig bodies' swept boxes come closer than the safety distance.
    The phases are read from the schedule's actions (:func:`timed_phases`), not from any planner's
    pairs; the boxes hold every position of every body over the segment (:mod:`.rig_envelopes`)."""
    d_safe = instance.safety_distance_mm
    out = []
    for ra, rb in combinations(instance.robots, 2):
        lanes = {}
        for r in (ra, rb):
            option = {a.ply: a.option for a in schedule.lane(r) if a.ply is not None and a.option is not None}
            lanes[r] = [
                (p, option[p.ply])
                for p in timed_phases(instance, schedule, r)
                if len(instance.option(p.ply, option[p.ply]).robots) < len(instance.robots)
            ]
        for x, ox in lanes[ra]:
            for y, oy in lanes[rb]:
                if x.ply == y.ply or min(x.end, y.end) - max(x.start, y.start) <= ROUNDING_S:
                    continue
                worst = None
                for i, xs, xe in _segments_of(x):
                    for j, ys, ye in _segments_of(y):
                        if min(xe, ye) - max(xs, ys) <= ROUNDING_S:
                            continue
                        d, pa, pb = rig[x.ply, ox, ra, x.phase, i].distance(
                            rig[y.ply, oy, rb, y.phase, j], d_safe
                        )
                        if _close(d, d_safe) and (worst is None or d < worst[0]):
                            worst = (d, pa, pb, max(xs, ys), min(xe, ye))
                if worst is not None:
                    d, pa, pb, t0, t1 = worst
                    out.append(
                        f"workspace: {ra} {x.phase} {x.ply} while {rb} {y.phase} {y.ply} ({t0:.2f}-{t1:.2f}s): "
                        f"swept {pa} and {pb} {d:.0f} mm apart (safety {d_safe:.0f} mm)"
                    )
    return out
