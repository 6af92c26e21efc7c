"""Plan actions → timed robot waypoints and ply events (pure Python, seconds and metres).

Each plan action is split into the motions a viewer expects: pick = leave the parked pose, approach,
contact (vacuum on: the grip instant), dwell, lift; place = clear the table (up and towards the tool),
transport (carriage travels, the ply goes over the tool at a safe height), hover over the drop, descend
while the snake grippers bend to the surface, hold (release at the action's end); return = retreat
straight up, tuck the arm in (home pose on the spot), travel home. A ply wrapped around the mould is
laid crown first (:func:`wrap_roll`): flat over the crown, its middle touches, then the ends roll down
the flanks.

The pick table is shared: the plan gives it to one pick at a time, so a robot waits *parked* (home pose,
over its own side of the table) until its pick starts, and a robot that has just lifted a ply leaves the
table at once, before the next robot's approach reaches the table. An empty robot tucks its arm in
before travelling so it never sweeps over the crown the other robot may be working on. The rig
keyframes these waypoints; the cloth pins, hooks and checks use the ply events, so everything shares
one notion of time.

:func:`robot_waypoints` walks each robot's lane (:func:`_lane_waypoints`, which tracks what each gripper
holds from one action to the next) and hands each action to the function of its concern: :func:`_pick`,
:func:`_place` (off the table and over the tool: :func:`_transport`; a wrap: :func:`_roll_down`),
:func:`_return`.

Two plies per trip (plan field ``from_ply``): what each gripper holds is tracked per gripper; the
second pick (:func:`_second_pick`), the first place with the other ply riding along
(:func:`_carry_along`) and the place from the first drop (:func:`_place_from_drop`) are their own
functions, placing the riding gripper with :mod:`carry`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..analysis import arm_model
from ..base.errors import InputError
from ..geometry.vectors import cross3, norm
from ..model.kinds import ActionKind
from ..model.plan import Plan, PlanAction
from ..robot import pathtime, ptp, topp
from ..robot.kinematics import PoseRefused
from . import carry, reach
from .layout import Layout, RobotLayout, contact_frame, eye4

# the poses the durations of a real arm are timed between (core.analysis.arm_model): one source
HOVER_M = arm_model.HOVER_MM / 1000  # approach / hover distance above a contact along its normal
LIFT_M = arm_model.LIFT_MM / 1000  # lift above the table after gripping
CLEAR_M = 0.30  # clearance above the higher of lift and hover while transporting
RETREAT_M = arm_model.RETREAT_MM / 1000

# leaving the shared pick table: within CLEAR_S of the place's start (capped by the transport's duration)
# the lifted ply moves CLEAR_DX_M towards the tool and rises CLEAR_RISE_M, staying below the next
# robot's approach, which comes down from its parked pose above its own side of the table
CLEAR_DX_M = 1.0
CLEAR_RISE_M = 0.5
CLEAR_S = 1.5
LANE_M = 0.6  # a lone carrier's path bends this far towards its own side at mid-transport
#: shares of LANE_M tried in turn for a real arm (the first it follows in one configuration)
LANE_SCALES = (1.0, 0.75, 0.5, 0.25, 0.0)

TRANSPORT_STEPS = 8
WRAP_MIN_DEG = 60.0  # drops this far apart around the mould are draped crown first
ROLL_STEPS = 6
ROLL_SLACK = 0.03  # flat over the crown the ply hangs this much slack between the grippers
UP = np.array([0.0, 0.0, 1.0])
TOUCH = 0.24  # a wrap ply's middle touches the crown this far into its descent, then the ends roll down


@dataclass(frozen=True)
class Phases:
    """Fractions of an action's duration at which its phases end, from the cell's timing.

    The planner built each action from the cell's ``timing`` (core/analysis/durations.py): pick = approach +
    vacuum + lift, place = transport + drape, return = axis travel + retract. The same numbers split
    the action here, scaled to the action's planned duration, so the motion is the one that was timed.
    """

    pick_hover: float
    pick_contact: float
    pick_dwell: float
    place_over: float
    place_touch: float
    place_contact: float
    return_retreat: float
    return_tuck: float
    #: a real arm's legs (s; :func:`model_phases`): approach, grip, lift, transport, down onto the drop
    legs: tuple[float, ...] = ()
    #: per robot of a real arm (id, drop -> retreat s, retreat -> home s): its return is the retreat and
    #: one synchronised PTP home, E1 included, as its duration was timed; no tuck stop
    back: tuple[tuple[str, float, float], ...] = ()
    #: a real arm's carry (s): each straight piece of its Cartesian path from the lift to the hover
    #: (:func:`carry_times`), the same for every robot of a team
    carry: tuple[float, ...] = ()


def phases(timing, pick_s: float, place_s: float, return_s: float, area_m2: float, team: bool) -> Phases:
    """The phase fractions of one ply's pick/place and of the return after it (``timing``: core Timing).

    The hover is reached after three quarters of the approach (the last quarter descends onto the
    grip); the snakes descend and bend during the first 5/8 of the drape and hold for the rest.
    """
    pick_total = timing.approach_s + timing.vacuum_s + timing.lift_s
    contact = timing.approach_s / pick_total
    dwell = (timing.approach_s + timing.vacuum_s) / pick_total
    drape = timing.drape_base_s + timing.drape_s_per_m2 * area_m2 + (timing.team_sync_s if team else 0.0)
    over = float(np.clip(1.0 - drape / place_s, 0.3, 0.8)) if place_s > 0 else 0.6
    down = over + 0.625 * (1.0 - over)
    retreat = float(np.clip(0.5 * timing.retract_s / return_s, 0.1, 0.4)) if return_s > 0 else 0.25
    return Phases(
        0.75 * contact,
        contact,
        dwell,
        over,
        over + TOUCH * (down - over),
        down,
        retreat,
        min(0.9, 2 * retreat),
    )


DEFAULT_PHASES = Phases(0.3, 0.4, 0.65, 0.6, 0.66, 0.85, 0.25, 0.45)  # a layout without cell timing


def _pose_dicts(poses) -> list[dict]:
    return [
        {"gripper": p.gripper, "position_mm": p.position_mm, "normal": p.normal, "direction": p.direction}
        for p in poses
    ]


def _fit(legs: list[float], budget: float) -> list[float]:
    """``legs`` shrunk in proportion to fit ``budget`` (s) when they do not (a team: the slowest robot of
    each leg may differ); unchanged when they fit."""
    total = sum(legs)
    return [x * budget / total for x in legs] if total > budget > 0 else legs


def model_phases(layout: Layout, pick: PlanAction, place: PlanAction, ret_s: float) -> Phases | None:
    """The phases of a ply whose robots all name a model: each leg as long as the model's PTP between its
    poses (:func:`core.analysis.arm_model.motion`, the times the planner's durations summed), so the rig
    plays every leg in the time the planner allowed for it. A team's leg lasts as long as its slower
    robot's. None when a robot has no model or its poses are refused (the cell's timing split then)."""
    robots = [layout.robot(rid) for rid in place.robots]
    if layout.timing is None or any(r.cell_robot is None for r in robots):
        return None
    grips, drops = _pose_dicts(pick.grips), _pose_dicts(place.drops)
    at_mm = {}
    for r in robots:
        ax = place.axis.get(r.id)
        at_mm[r.id] = float(ax.to_mm) if ax is not None else float(r.cell_robot.table_axis_mm)
    try:
        motions = carried_motions(robots, grips, drops, at_mm)
    except PoseRefused:
        return None
    legs = [max(m.legs[k] for m in motions.values()) for k in range(len(arm_model.POSES) - 1)]
    pick_s, place_s = float(pick.end_s - pick.start_s), float(place.end_s - place.start_s)
    vacuum = layout.timing.vacuum_s
    if pick_s <= vacuum or place_s <= 0:
        return None
    approach, grip, lift = _fit(legs[0:3], pick_s - vacuum)
    transport, down = _fit(legs[3:5], place_s)
    pieces = next(iter(motions.values())).carry
    carry_s = tuple(x * transport / sum(pieces) for x in pieces) if sum(pieces) > 0 else ()
    over, contact = transport / place_s, (transport + down) / place_s
    roll = next(iter(motions.values())).roll  # a wrap: the touch where the descent's PTP ends
    touch = roll[0] / sum(roll) if roll and sum(roll) > 0 else TOUCH
    base = phases(layout.timing, pick_s, place_s, ret_s, 0.0, len(robots) > 1)
    return Phases(
        approach / pick_s,
        (approach + grip) / pick_s,
        (approach + grip + vacuum) / pick_s,
        over,
        over + touch * (contact - over),
        contact,
        base.return_retreat,
        base.return_tuck,
        (approach, grip, lift, transport, down),
        tuple((rid, m.legs[5], m.legs[6]) for rid, m in motions.items()),
        carry_s,
    )


def carried_motions(
    robots: list[RobotLayout], grips: list[dict], drops: list[dict], at_mm: dict[str, float]
) -> dict[str, arm_model.Motion]:
    """Per robot (real arms), :func:`core.analysis.arm_model.motion` with its transport leg (lift ->
    over) the time of the Cartesian carry the rig plays (:func:`carry_times`), not a PTP's: a team's
    pieces each as long as its slower robot's, so both arms are at the same share at every instant.
    The planner's durations (``core.analysis.durations``) and :func:`model_phases` both take them from
    here: one source of time. Raises :class:`PoseRefused` as ``motion`` does."""
    team = len(robots) > 1
    motions = {r.id: arm_model.motion(r.cell_robot, at_mm[r.id], grips, drops, team) for r in robots}
    pieces = []
    for r in robots:
        held, over, mine = carry_frames(r, grips, drops, team)
        frm, to = float(r.cell_robot.table_axis_mm) / 1000.0, at_mm[r.id] / 1000.0
        # a lone robot on its time-optimal profile; one gripper alone may have the bar turn half a turn on
        # the way (arm_model.turns), as part of the path that profile times (bar_turn)
        route = carry_route(r, held, over, mine, frm, to, not team)
        turn = bar_turn(r, route, *motions[r.id].turned) if not team and len(mine) == 1 else None
        pieces.append(carry_times(r, route, not team, turn))
    carry_s = tuple(float(x) for x in np.max(np.array(pieces), axis=0))
    rolls = {r.id: roll_times(r, grips, drops, at_mm[r.id] / 1000.0, team) for r in robots}
    timed = [v[:2] for v in rolls.values() if v is not None]
    roll_s = tuple(float(x) for x in np.max(np.array(timed), axis=0)) if len(timed) == len(robots) else ()
    out = {}
    for rid, m in motions.items():
        down = sum(roll_s) if roll_s else m.legs[4]
        # off a wrap the arm leaves from the roll's configuration, not the PTP's: the longer of the two
        back = m.legs[5:]
        if roll_s and (r := rolls[rid]) is not None:
            back = (max(back[0], r[2]), max(back[1], r[3]))
        legs = (*m.legs[:3], sum(carry_s), down, *back)
        out[rid] = replace(
            m, transport_s=legs[3] + legs[4], back_s=legs[5] + legs[6], legs=legs, carry=carry_s, roll=roll_s
        )
    return out


#: the waypoints whose following segment is a real arm's roll of a wrap down the mould (rig.carry_keys)
ROLL_LABELS = ("touch", "roll")


def roll_route(robot: RobotLayout, drops, at_m: float, team: bool) -> list[Waypoint] | None:
    """A real arm's descent and roll onto a wrap as untimed waypoints (t = 0): the hover, the touch
    (flat over the crown), the roll steps down the flanks and the drop (at rest), this robot's grippers
    only, the carriage at ``at_m``; None where the drops are no wrap (:func:`wrap_roll`)."""
    _, over, own = carry_frames(robot, [], drops, team)
    roll_all = wrap_roll({str(_gid(q)): contact_frame(q) for q in drops})
    if not roll_all or not own:
        return None
    flat = dict.fromkeys(own, 0.0)
    out = [Waypoint(0.0, at_m, {g: over[g] for g in own}, flat, "over", rest=True)]
    for k in range(ROLL_STEPS):
        out.append(Waypoint(0.0, at_m, {g: roll_all[g][k] for g in own}, flat, ROLL_LABELS[k > 0]))
    out.append(Waypoint(0.0, at_m, own, flat, "drop", rest=True))
    return out


def roll_times(
    robot: RobotLayout, grips, drops, at_m: float, team: bool
) -> tuple[float, float, float, float] | None:
    """(descent, roll, retreat, home) seconds of a real arm onto a wrap and off it, as the rig keys them:
    the hover to the touch one synchronised PTP (:func:`core.robot.ptp.line_duration`), the touch to the
    drop one Cartesian run from rest to rest through the roll steps (keyed every frame on
    :data:`core.robot.ptp.CARRY_PROFILE`, ``rig.carry_keys``), timed as a carry piece is
    (:func:`carry_times`); then up off the drop and home (E1 back at the table), each a PTP from the
    roll's configuration. None: no wrap. The roll turns the pads by the wrap's angle, which can take the
    wrist through a near-singular pose where A4 and A6 turn fast: its time is the joints', not the pads'
    path length's, and the arm leaves the drop in the configuration the roll ended in."""
    route = roll_route(robot, drops, at_m, team)
    if route is None:
        return None
    model, track, cell_robot = robot.model, robot.track, robot.cell_robot
    assert model is not None and track is not None and cell_robot is not None
    _, speeds, accels = ptp.axis_limits(model, track)
    retreat = {g: _shift(f, RETREAT_M, UP) for g, f in route[-1].contacts.items()}
    path = [(route[0].carriage_m, route[0].contacts), *_sampled(route[1:], CARRY_SAMPLES), (at_m, retreat)]
    q = reach.joints_along(robot, path)
    table = float(cell_robot.table_axis_mm)
    park = arm_model.base_frame(cell_robot, table) @ arm_model.home_pose()
    home = np.append(arm_model.joints(cell_robot, table, park).q, table)
    roll = (  # a lone robot's pair on its time-optimal profile, as rig._shapes keys it
        carry_shape(robot, route[1:]).duration
        if not team and len(route[0].contacts) > 1
        else pathtime.path_duration(q[1:-1], speeds, accels, ptp.CARRY_PROFILE)
    )
    return (
        ptp.line_duration(model, q[0, :6], q[1, :6]),
        roll,
        ptp.line_duration(model, q[-2], q[-1], track),
        ptp.line_duration(model, q[-1], home, track),
    )


#: IK samples per segment of a real arm's carry route (:func:`carry_times`)
CARRY_SAMPLES = 8
#: the route's waypoints where a real arm's carry rests: the clear point, the top (mid) and the hover
#: (the path turns a corner at the first two: a constant speed through them steps the joint speeds)
CARRY_PIECE_ENDS = (1, 1 + TRANSPORT_STEPS // 2, 1 + TRANSPORT_STEPS)


def carry_frames(robot: RobotLayout, grips, drops, team: bool):
    """(held, over, own drops): the world frames (m) a carry goes from and to, as :func:`_place` builds
    them from the pick's grips and the place's drops (typed poses or their JSON dicts)."""
    mine = robot.gripper_ids
    own = {str(_gid(q)): contact_frame(q) for q in drops if _gid(q) in mine}
    every = {str(_gid(q)): contact_frame(q) for q in drops}
    roll_all = wrap_roll(every)
    over = {
        g: _shift(roll_all[g][0] if roll_all else f, HOVER_M, UP) for g, f in (every if team else own).items()
    }
    gripped = {str(_gid(q)): contact_frame(q) for q in grips}
    if team:
        held = {g: _shift(gripped[g], LIFT_M, UP) if g in gripped else h for g, h in over.items()}
    else:
        held = {g: _shift(f, LIFT_M, UP) for g, f in gripped.items() if g in mine}
    return held, over, own


def _gid(q) -> str:
    return q["gripper"] if isinstance(q, dict) else q.gripper


def _clearing(held: dict[str, np.ndarray], over: dict[str, np.ndarray]):
    """(top, the clear frames): the transport's height and the first move off the table (see
    :func:`_transport`)."""
    top = max(max(f[2, 3] for f in held.values()), max(f[2, 3] for f in over.values())) + CLEAR_M
    dx = float(np.mean([over[g][0, 3] - held[g][0, 3] for g in over]))
    shift = np.sign(dx) * min(CLEAR_DX_M, 0.5 * abs(dx))
    clear = {}
    for g, h in held.items():
        c = h.copy()
        c[0, 3] += shift
        c[2, 3] = min(top, h[2, 3] + CLEAR_RISE_M)
        clear[g] = c
    return top, clear


def carry_route(
    robot: RobotLayout,
    held: dict[str, np.ndarray],
    over: dict[str, np.ndarray],
    drops: dict[str, np.ndarray],
    frm: float,
    to: float,
    alone: bool,
) -> list[Waypoint]:
    """A real arm's carry as untimed waypoints (t = 0): held -> clear -> mid (over the tool, bent by
    the lane) -> over, the path of :func:`_carry_path`. The carriage moves from ``frm`` to ``to`` (m)
    in proportion to the carried pads' path length, so the route is geometry only and can be timed
    before the plan exists. The lane: the largest of :data:`LANE_SCALES` the arm follows in one
    configuration (a lone carrier), none for a team."""
    flat = dict.fromkeys(drops, 0.0)
    held = {g: held.get(g, over[g]) for g in over}
    top, clear = _clearing(held, over)
    scales = LANE_SCALES if alone else (0.0,)
    wps: list[Waypoint] = []
    for scale in scales:
        bend = -robot.facing * (LANE_M * scale) if alone else np.zeros(3)
        mid = _mid_frames(clear, over, bend, top)
        frames = [held, clear] + [
            carried_path(clear, mid, over, k / TRANSPORT_STEPS) for k in range(1, TRANSPORT_STEPS + 1)
        ]
        frames = [{g: f for g, f in fs.items() if g in drops} for fs in frames]
        centre = np.array([np.mean([f[:3, 3] for f in fs.values()], axis=0) for fs in frames])
        length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centre, axis=0), axis=1))])
        share = length / length[-1] if length[-1] > 0 else np.linspace(0.0, 1.0, len(frames))
        labels = ["transport", "clear"] + ["transport"] * (TRANSPORT_STEPS - 1) + ["over"]
        wps = [
            Waypoint(0.0, frm + float(u) * (to - frm), fs, flat, lab, rest=k in CARRY_PIECE_ENDS)
            for k, (fs, u, lab) in enumerate(zip(frames, share, labels, strict=True))
        ]
        if robot.model is None or scale == scales[-1] or reach.holds_one_configuration(robot, _sampled(wps)):
            break
    return wps


def carry_times(
    robot: RobotLayout, route: list[Waypoint], alone: bool = False, turn: BarTurn | None = None
) -> tuple[float, ...]:
    """Seconds of each rest-to-rest piece of a real arm's carry ``route`` (split at
    :data:`CARRY_PIECE_ENDS`). A team's: the route sampled :data:`CARRY_SAMPLES` times a segment as the
    rig keys it (poses blended, carriage linear), solved by the model's IK in one configuration, and
    timed by :func:`core.robot.pathtime.path_duration` on :data:`core.robot.ptp.CARRY_PROFILE` within
    every joint's and E1's speed and acceleration (both arms keep the same share at every instant). A
    lone robot's (``alone``): the time-optimal profile along it (:func:`carry_shape`), which slows
    down only where the joints need it (a nearly straight wrist turning A4 and A6 fast), with one
    gripper's half turn of the bar (``turn``, :func:`bar_turn`) part of the path."""
    model, track = robot.model, robot.track
    assert model is not None and track is not None
    if alone:
        out, start, n = [], 0, len(route) - 1
        for end in CARRY_PIECE_ENDS:
            on = None if turn is None else turn.on(start, end, n)
            out.append(carry_shape(robot, route[start : end + 1], on).duration)
            start = end
        return tuple(out)
    _, speeds, accels = ptp.axis_limits(model, track)
    samples = _sampled(route, CARRY_SAMPLES)
    q = reach.joints_along(robot, samples)
    out = []
    start = 0
    for end in CARRY_PIECE_ENDS:
        lo, hi = start * CARRY_SAMPLES, end * CARRY_SAMPLES
        out.append(pathtime.path_duration(q[lo : hi + 1], speeds, accels, ptp.CARRY_PROFILE))
        start = end
    return tuple(out)


#: samples a segment of a lone robot's carry piece for its time-optimal profile (:func:`carry_shape`),
#: before the grid is refined where a joint turns more than :data:`TOPP_STEP_DEG` between two samples
TOPP_SAMPLES = 8
TOPP_STEP_DEG = 0.5
#: at most this many halvings of a sample step (a nearly straight wrist turns A4 and A6 by 140 deg
#: within a few per cent of the path: 2 samples there become 2^7)
TOPP_REFINE = 7
#: the share of each axis's speed and acceleration that profile uses: the limits hold at the samples,
#: and the rig's keys between them see the joints' curvature the samples smooth (measured: up to 10 %)
TOPP_MARGIN = 0.9


def _sampled_at(piece: list[Waypoint], s: np.ndarray) -> list[tuple[float, dict[str, np.ndarray]]]:
    """(carriage, contacts) at the path positions ``s`` (0..1, every segment of ``piece`` an equal
    share, as a carry piece's run keys it: ``rig._run_keys``), blended as :func:`_sampled` blends."""
    n = len(piece) - 1
    g = np.asarray(s, float) * n
    seg = np.minimum(np.floor(g).astype(np.int64), n - 1)
    u = g - seg
    ca = np.array([w.carriage_m for w in piece], float)
    cs = (ca[seg] + u * (ca[seg + 1] - ca[seg])).tolist()
    frames = {}
    for gr in piece[-1].contacts:
        st = np.array([w.contacts[gr] for w in piece])
        frames[gr] = _blend_many(st[seg], st[seg + 1], u)
    return [(c, {gr: f[k] for gr, f in frames.items()}) for k, c in enumerate(cs)]


#: carry_shape's profiles by piece (the robot's model and track, the pads' frames and the carriage along
#: it): the analysis, the verify loop's plans and the export key the same pieces again and again
_SHAPES: dict[tuple, topp.PathProfile] = {}
SHAPE_CACHE = 4096


def carry_shape(robot: RobotLayout, piece: list[Waypoint], turn: BarTurn | None = None) -> topp.PathProfile:
    """:func:`_carry_shape`, computed once per piece (its geometry: the same profile to the bit)."""
    ids = tuple(piece[-1].contacts)
    key = (
        robot.id,
        robot.model,
        robot.track,
        ids,
        np.array([[w.contacts[g] for g in ids] for w in piece], float).tobytes(),
        np.array([w.carriage_m for w in piece], float).tobytes(),
        turn,
    )
    shape = _SHAPES.get(key)
    if shape is None:
        if len(_SHAPES) >= SHAPE_CACHE:
            _SHAPES.clear()
        shape = _SHAPES[key] = _carry_shape(robot, piece, turn)
    return shape


def _carry_shape(robot: RobotLayout, piece: list[Waypoint], turn: BarTurn | None) -> topp.PathProfile:
    """The time-optimal rest-to-rest profile of a lone real arm along one carry piece (its waypoints
    from rest to rest, :data:`CARRY_PIECE_ENDS`, or a roll): the piece sampled :data:`TOPP_SAMPLES`
    times a segment as the rig keys it and refined where a joint turns fast, the joints by the model's
    IK in one configuration, within :data:`TOPP_MARGIN` of every axis's speed and acceleration
    (:mod:`core.robot.topp`). The analysis times the piece by it and the rig keys the piece on it
    (``rig.carry_keys``), stretched to the piece's planned time: one source of time. ``turn``: one
    gripper's bar turning half a turn on the piece, in path space (:func:`bar_turn`)."""
    model, track = robot.model, robot.track
    assert model is not None and track is not None
    _, speeds, accels = ptp.axis_limits(model, track)
    s = np.linspace(0.0, 1.0, (len(piece) - 1) * TOPP_SAMPLES + 1)

    def joints(s: np.ndarray) -> np.ndarray:
        return reach.joints_along(robot, _sampled_at(piece, s), None if turn is None else turn.at(s))

    q = joints(s)
    for _ in range(TOPP_REFINE):
        coarse = np.abs(np.diff(q[:, :6], axis=0)).max(axis=1) > TOPP_STEP_DEG
        if not coarse.any():
            break
        s = np.sort(np.concatenate([s, 0.5 * (s[:-1] + s[1:])[coarse]]))
        q = joints(s)
    return topp.profile(q, TOPP_MARGIN * speeds, TOPP_MARGIN * accels, s)


@dataclass(frozen=True)
class BarTurn:
    """One gripper's bar turning half a turn in the air along a lone real arm's carry, in path space:
    from ``start`` (0: as it hangs at the grip's state, 1: turned), each ramp ``(s0, s1, to)`` eases the
    share of the turn to ``to`` between the path positions ``s0`` and ``s1`` (0..1 of the route, every
    segment an equal share, as :func:`_sampled_at`), smoothstep in s: the turn is part of the path the
    time-optimal profile times (:func:`carry_shape`), so A4 and A6 turn within their limits, and the
    rig keys each frame's share at its path position (``rig._run_keys``)."""

    start: float
    ramps: tuple[tuple[float, float, float], ...]

    def at(self, s: np.ndarray) -> np.ndarray:
        """The share of the half turn at the path positions ``s``."""
        s = np.asarray(s, float)
        out = np.full(s.shape, self.start)
        for s0, s1, to in self.ramps:
            x = np.clip((s - s0) / (s1 - s0), 0.0, 1.0) if s1 > s0 else (s >= s0).astype(float)
            eased = x * x * (3.0 - 2.0 * x)  # no speed step at either end
            out = np.where(s >= s0, out + (to - out) * eased, out)
        return out

    def on(self, i0: int, i1: int, n: int) -> BarTurn:
        """The same turn on the piece between the route's waypoints ``i0`` and ``i1`` (of ``n``
        segments), its positions 0..1 of the piece."""
        k, shift = n / (i1 - i0), i0 / n
        return BarTurn(
            self.start, tuple(((s0 - shift) * k, (s1 - shift) * k, to) for s0, s1, to in self.ramps)
        )


def bar_turn(robot: RobotLayout, route: list[Waypoint], start: bool, goal: bool) -> BarTurn | None:
    """The half turns of one gripper's bar along a lone real arm's carry ``route`` (held -> clear ->
    over, :func:`carry_route`), from its state at the grip (``start``, turned or not) into the drop's
    (``goal``), in the air after the clear move, decided on the route sampled :data:`TOPP_SAMPLES` times
    a segment (as the rig decided on its keys):

    - *away* from its state where the model stops reaching the path in it but reaches it the other
      way, the turn ending there and starting at the clear point or the previous turn's end
      (measured: the sample's P23 on the fitted KR 210 cell, turned at the table, unreachable turned
      for 3.8 s of the carry);
    - *into* the drop's state from the first position from which the model reaches the rest of the
      path in it, ending where the state before stops reaching it, at the hover at the latest (P08:
      turned as soon as the ply was clear, its flange beyond reach for 17 keys).

    No ramp: the bar keeps its state throughout (the profile is timed in it, not in the first state
    that follows the path, :func:`core.motion.reach.joints_along`). None: not one gripper of a real
    arm, or no position from which the drop's state holds to the hover (the rig then turns the bar by
    time, ``rig._timed_turns``, and the motion check names what it cannot reach). Intermediate angles
    are not checked here; the check sees them."""
    if robot.model is None or len(route) < 3 or any(len(w.contacts) != 1 for w in route):
        return None
    n = len(route) - 1
    s = np.linspace(0.0, 1.0, n * TOPP_SAMPLES + 1)
    path = _sampled_at(route, s)
    reach_in = {b: reach.reachable_along(robot, path, b) for b in (False, True)}
    onward = np.logical_and.accumulate(reach_in[goal][::-1])[::-1]
    clear = TOPP_SAMPLES  # route[1], the clear point
    ramps: list[tuple[float, float, float]] = []
    state, last = start, float(s[clear])
    for j in range(clear + 1, len(s)):
        if state != goal and bool(onward[j]):
            u = next((m for m in range(j, len(s)) if not reach_in[state][m]), len(s))
            end = float(s[u - 1]) if u - 1 > j else min(1.0, float(s[j]) + 1.0 / n)
            ramps.append((float(s[j]), end, float(goal)))
            state = goal
            break
        if not reach_in[state][j] and reach_in[not state][j]:
            ramps.append((last, float(s[j]), float(not state)))
            state, last = not state, float(s[j])
    return BarTurn(float(start), tuple(ramps)) if state == goal else None


def action_phases(layout: Layout) -> dict[str, Phases]:
    """Per ply of the plan: the phases of its pick and place (and of the return that follows them)."""
    plan = layout.document
    out: dict[str, Phases] = {}
    # two plies per trip move through other poses than one ply's motion: the cell's timing split
    in_trips = {a.ply for trip in plan.trips() for a in trip}
    for ply in plan.plies:
        acts = {
            a.kind: a for a in plan.actions if a.ply == ply and a.kind in (ActionKind.PICK, ActionKind.PLACE)
        }
        if layout.timing is None or len(acts) < 2:
            out[ply] = DEFAULT_PHASES
            continue
        pk, pl = acts[ActionKind.PICK], acts[ActionKind.PLACE]
        ret = plan.action(ActionKind.RETURN, ply)
        ret_s = float(ret.end_s - ret.start_s) if ret else 0.0
        model = None if ply in in_trips else model_phases(layout, pk, pl, ret_s)
        if model is not None:
            out[ply] = model
            continue
        try:
            area = layout.ply(ply).area_m2
        except KeyError:
            area = 0.0
        out[ply] = phases(
            layout.timing,
            float(pk.end_s - pk.start_s),
            float(pl.end_s - pl.start_s),
            ret_s,
            area,
            len(pl.robots) > 1,
        )
    return out


def _blend(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    """Frame between ``a`` and ``b``: position linear, normal and length direction blended, re-orthonormalised."""
    n = (1 - u) * a[:3, 2] + u * b[:3, 2]
    n /= norm(n)
    x = (1 - u) * a[:3, 0] + u * b[:3, 0]
    x -= n * float(x @ n)
    x /= norm(x)
    m = eye4()
    m[:3, 0], m[:3, 1], m[:3, 2] = x, cross3(n, x), n
    m[:3, 3] = (1 - u) * a[:3, 3] + u * b[:3, 3]
    return m


def _blend_many(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """:func:`_blend` of (K, 4, 4) frames ``a`` and ``b`` at (K,) shares ``u``, all in one numpy pass: the
    same operations elementwise, the dot products summed left to right as ``v.dot(v)`` of three values
    (so each frame is bitwise :func:`_blend`'s)."""
    w = (1 - u)[:, None]
    v = u[:, None]
    n = w * a[:, :3, 2] + v * b[:, :3, 2]
    n /= np.sqrt(n[:, 0] * n[:, 0] + n[:, 1] * n[:, 1] + n[:, 2] * n[:, 2])[:, None]
    x = w * a[:, :3, 0] + v * b[:, :3, 0]
    x -= n * (x[:, 0] * n[:, 0] + x[:, 1] * n[:, 1] + x[:, 2] * n[:, 2])[:, None]
    x /= np.sqrt(x[:, 0] * x[:, 0] + x[:, 1] * x[:, 1] + x[:, 2] * x[:, 2])[:, None]
    m = np.zeros((len(u), 4, 4))
    m[:, :3, 0], m[:, :3, 2], m[:, 3, 3] = x, n, 1.0
    m[:, 0, 1] = n[:, 1] * x[:, 2] - n[:, 2] * x[:, 1]
    m[:, 1, 1] = n[:, 2] * x[:, 0] - n[:, 0] * x[:, 2]
    m[:, 2, 1] = n[:, 0] * x[:, 1] - n[:, 1] * x[:, 0]
    m[:, :3, 3] = w * a[:, :3, 3] + v * b[:, :3, 3]
    return m


def _rot_x(beta: float) -> np.ndarray:
    c, s = np.cos(beta), np.sin(beta)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def wrap_roll(drops: dict[str, np.ndarray], steps: int = ROLL_STEPS) -> dict[str, list[np.ndarray]] | None:
    """Crown-first drape of a ply wrapped around a cylinder (axis along X): gripper frames, flat → drop.

    For drops whose normals are ``WRAP_MIN_DEG`` or more apart on one cylinder (normals across the axis,
    one centre line), each gripper follows the involute of the mould's section: the ply rests on the
    mould up to a tangency angle φ and runs straight along the tangent from there, so the gripper is at
    the tangency point plus the remaining arc length along the tangent. φ = 0 is the ply flat over the
    crown (its middle touches first); φ = the drop's angle is the drop itself. The remaining length is
    shortened by ``ROLL_SLACK`` so the ply is never pulled taut. Returns ``steps + 1`` frames per gripper
    (index 0 = flat over the crown, last = the drop frame), or None when the drops are no such wrap.
    """
    if len(drops) < 2:
        return None
    ids = list(drops)
    n = np.array([drops[g][:3, 2] for g in ids])
    p = np.array([drops[g][:3, 3] for g in ids])
    if np.max(np.abs(n[:, 0])) > 0.05:
        return None
    cos = np.clip(n @ n.T, -1, 1)
    if np.degrees(np.arccos(cos.min())) < WRAP_MIN_DEG:
        return None
    i, j = np.unravel_index(int(np.argmin(cos)), cos.shape)
    dn = n[i, 1:] - n[j, 1:]
    radius = float((p[i, 1:] - p[j, 1:]) @ dn / (dn @ dn))
    centre = p[:, 1:] - radius * n[:, 1:]
    if radius <= 0 or np.max(np.linalg.norm(centre - centre.mean(0), axis=1)) > 0.01:
        return None
    c = centre.mean(0)
    out: dict[str, list[np.ndarray]] = {}
    for g, f in drops.items():
        r = float(np.linalg.norm(f[1:3, 3] - c))
        alpha = float(np.arctan2(f[1, 2], f[2, 2]))  # angle of the normal from straight up, signed by y
        frames = []
        for k in range(steps + 1):
            phi = alpha * k / steps
            normal = np.array([np.sin(phi), np.cos(phi)])
            tangent = np.sign(alpha) * np.array([np.cos(phi), -np.sin(phi)])
            rest = r * abs(alpha - phi) * (1.0 - ROLL_SLACK)
            m = np.eye(4)
            m[:3, :3] = _rot_x(alpha - phi) @ f[:3, :3]
            m[:3, 3] = (f[0, 3], *(c + r * normal + rest * tangent))
            frames.append(m)
        out[g] = frames
    return out


def _mid_frames(
    clear: dict[str, np.ndarray], over: dict[str, np.ndarray], lane: np.ndarray, top: float
) -> dict[str, np.ndarray]:
    """The transport's middle: halfway from the clear point to the hover, bent by ``lane``, at ``top``."""
    mid = {}
    for g, f in over.items():
        m = f.copy()
        m[:3, 3] = 0.5 * (clear[g][:3, 3] + f[:3, 3]) + lane
        m[2, 3] = top
        mid[g] = m
    return mid


def _carry_path(
    clear: dict[str, np.ndarray],
    over: dict[str, np.ndarray],
    drops: dict[str, np.ndarray],
    lane: np.ndarray,
    top: float,
    flat: dict[str, float],
    timing: tuple[float, float, float, float],
    axis: tuple[float, float],
) -> list[Waypoint]:
    """The clear waypoint and the transport to the hover over the drop: clear -> mid (over the tool at
    ``top``, bent by ``lane``) -> over; ``timing`` = (start, share of the place to the hover, the place's duration, time to clear)."""
    (t0, share, d, t_clear), (frm, to) = timing, axis
    u_clear = t_clear / (share * d)
    mid = _mid_frames(clear, over, lane, top)
    mine = {g: f for g, f in clear.items() if g in drops}
    out = [Waypoint(t0 + t_clear, frm + u_clear * (to - frm), mine, flat, "clear")]
    # dense waypoints keep the Cartesian path nearly straight; the grippers of one arm, or of a team,
    # move as one body (their spacing kept through a turn)
    for k in range(1, TRANSPORT_STEPS + 1):
        u = k / TRANSPORT_STEPS
        contacts = {g: f for g, f in carried_path(clear, mid, over, u).items() if g in drops}
        v = u_clear + u * (1 - u_clear)
        out.append(
            Waypoint(
                t0 + v * share * d,
                frm + v * (to - frm),
                contacts,
                flat,
                "over" if k == TRANSPORT_STEPS else "transport",
            )
        )
    return out


def _sampled(
    wps: list[Waypoint], per: int = reach.SAMPLES_PER_PIECE
) -> list[tuple[float, dict[str, np.ndarray]]]:
    """(carriage, contacts) along ``wps`` at ``per`` samples a piece, blended as the rig's carry keys are
    (``core.motion.rig.carry_keys``)."""
    out = [(wps[0].carriage_m, wps[0].contacts)]
    us = np.array([k / per for k in range(1, per + 1)])
    for a, b in zip(wps, wps[1:], strict=False):
        frames = {
            g: _blend_many(np.broadcast_to(a.contacts[g], (per, 4, 4)), np.broadcast_to(m, (per, 4, 4)), us)
            for g, m in b.contacts.items()
        }
        for k, u in enumerate(us.tolist()):
            out.append(
                (a.carriage_m + u * (b.carriage_m - a.carriage_m), {g: f[k] for g, f in frames.items()})
            )
    return out


def _path_point(held: np.ndarray, mid: np.ndarray, over: np.ndarray, u: float) -> np.ndarray:
    """Point ``u`` ∈ [0, 1] along held → mid (over the tool at a safe height) → over the drop."""
    return _blend(held, mid, 2 * u) if u <= 0.5 else _blend(mid, over, 2 * u - 1)


def _rot_z(phi: float) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def carried_path(
    held: dict[str, np.ndarray], mid: dict[str, np.ndarray], over: dict[str, np.ndarray], u: float
) -> dict[str, np.ndarray]:
    """The grippers of one arm carrying a ply, ``u`` ∈ [0, 1] along held → mid → over, moved as one body.

    Their centre follows held → mid → over; the set turns about the vertical by the yaw that takes its
    held layout to its drop layout, and only what that turn leaves (the drop's tilt, the chord of a
    curved mould) is blended. Blending each gripper on its own path instead cuts the corner of a turn:
    two grippers a distance d apart, turned by θ, pass d·cos(θ/2) apart at the middle — the dome's G2
    (turned 84°) was carried with its pads 230 mm closer than it was gripped, and folded.
    """
    if len(over) < 2:
        return {g: _path_point(held[g], mid[g], over[g], u) for g in over}
    ids = list(over)
    p0 = np.array([held[g][:3, 3] for g in ids])
    p1 = np.array([over[g][:3, 3] for g in ids])
    c0, c1 = p0.mean(axis=0), p1.mean(axis=0)
    cm = np.mean([mid[g][:3, 3] for g in ids], axis=0)
    a, b = p0 - c0, p1 - c1
    cross = float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    dot = float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    phi = float(np.arctan2(cross, dot)) if abs(cross) + abs(dot) > 1e-12 else 0.0
    back, turn = _rot_z(-phi), _rot_z(u * phi)
    centre = c0 + 2 * u * (cm - c0) if u <= 0.5 else cm + (2 * u - 1) * (c1 - cm)
    out = {}
    for k, g in enumerate(ids):
        start, end = np.eye(4), np.eye(4)
        start[:3, :3], start[:3, 3] = held[g][:3, :3], a[k]
        end[:3, :3], end[:3, 3] = back @ over[g][:3, :3], back @ b[k]
        m = _blend(start, end, u)
        m[:3, :3] = turn @ m[:3, :3]
        m[:3, 3] = centre + turn @ m[:3, 3]
        out[g] = m
    return out


@dataclass(frozen=True, eq=False)
class Waypoint:
    """A robot's state at time ``t``: carriage position and, per used gripper, its contact frame.

    ``contacts`` empty = the home pose. ``bend`` is the snake curvature (1/m) per gripper at ``t``.
    ``passive``: grippers of ``contacts`` that ride along beside the working one (see :mod:`carry`).
    """

    t: float
    carriage_m: float
    contacts: dict[str, np.ndarray] = field(default_factory=dict)
    bend: dict[str, float] = field(default_factory=dict)
    label: str = ""
    # grippers that only ride along (a carried ply, or an emptied gripper) while another one works: the
    # rig's bar follows the working pad and they hang beside it, pulled up their masts (two per trip)
    passive: tuple[str, ...] = ()
    #: another robot holds the same ply (a team's drop): its pads are beside this robot's
    team: bool = False
    #: a real arm's leg ending here: the least time (s) from the previous waypoint its PTP needs
    #: (:func:`on_frames` keeps it when the rig keys whole frames)
    min_s: float = 0.0
    #: a real arm's Cartesian carry comes to rest here (the end of one of its straight pieces,
    #: :data:`CARRY_PIECE_ENDS`): the rig keys each piece as its own rest-to-rest motion
    rest: bool = False
    #: one gripper's bar: the share of its half turn here, keyed at the path position on a lone real
    #: arm's carry (:class:`BarTurn`, ``rig._run_keys``); None: as the rig decides it (``rig.rig_poses``)
    turn: float | None = None


@dataclass(frozen=True)
class PlyEvents:
    """When things happen to a ply (s): grip, lift done, transport start, bend start, contact, release."""

    ply: str
    robots: tuple[str, ...]
    grippers: tuple[str, ...]
    pick_start: float
    grip: float
    lift: float
    place_start: float
    over: float
    contact: float
    release: float
    settle_until: float  # cloth frozen from here (next ply landing on it, or settle time elapsed)


def _shift(frame: np.ndarray, dist: float, along: np.ndarray | None = None) -> np.ndarray:
    m = frame.copy()
    m[:3, 3] += (frame[:3, 2] if along is None else along) * dist
    return m


def _poses(action: PlanAction, key: str, robot: RobotLayout, plan_path: str) -> dict[str, np.ndarray]:
    """The action's grip or drop frames (``key``) of ``robot``'s grippers (the cell says which are its own)."""
    poses = action.grips if key == "grips" else action.drops
    mine = robot.gripper_ids
    out = {p.gripper: contact_frame(p) for p in poses if p.gripper in mine}
    if not out:
        raise InputError(f"{plan_path}: {action.kind} of ply {action.ply} has no {key} for robot {robot.id}")
    return out


def _axis(action: PlanAction, robot: RobotLayout) -> tuple[float, float]:
    ax = action.axis.get(robot.id)
    if ax is None:
        return robot.table_axis_m, robot.table_axis_m
    return float(ax.from_mm) * 0.001, float(ax.to_mm) * 0.001


def robot_waypoints(
    layout: Layout,
    settle_s: float = 1.0,
    frame_s: float | None = None,
    phases: dict[str, Phases] | None = None,
) -> dict[str, list[Waypoint]]:
    """Waypoints per robot, sorted by time, starting and ending at home by the table.

    ``frame_s``: process seconds per video frame; the rig keys whole frames, so the straight steps of a
    two-ply trip's moves near the mould (:func:`_straight`) are kept that far apart (None: no limit).
    ``phases``: :func:`action_phases` of this layout when the caller has them already (they do not depend
    on the frame: the export keys the motion twice, for the continuous check and for the programs).
    """
    ph = action_phases(layout) if phases is None else phases
    return {robot.id: _lane_waypoints(layout, robot, ph, frame_s) for robot in layout.robots}


def _lane_waypoints(
    layout: Layout, robot: RobotLayout, ph: dict[str, Phases], frame_s: float | None
) -> list[Waypoint]:
    """One robot's waypoints over its lane of the plan: each action by its kind, what each gripper holds
    carried from one action to the next (two plies per trip: :func:`_second_pick`, :func:`_carry_along`,
    :func:`_place_from_drop`)."""
    path = str(layout.plan_path)
    wps = [Waypoint(0.0, robot.table_axis_m, label="home")]
    held: dict[str, np.ndarray] = {}  # per gripper: the pad frame of the ply it holds
    holds: dict[str, str] = {}  # per gripper: which ply it holds (two plies per trip: two grippers)
    for a in layout.document.lane(robot.id):
        p = ph.get(a.ply, DEFAULT_PHASES)
        own = [g for g in a.grippers if g in robot.gripper_ids]
        # grippers of this robot holding another ply than this action's: a two-ply trip
        carried = {g: f for g, f in held.items() if g not in own}
        if a.kind is ActionKind.PICK:
            if carried:
                wps += _second_pick(layout, robot, a, p, carried, holds)
                held = dict(wps[-1].contacts)
            else:
                wps += _pick(robot, a, p, path)
                held = wps[-1].contacts
            holds.update(dict.fromkeys(own, a.ply))
        elif a.kind is ActionKind.PLACE and a.from_ply:
            wps += _place_from_drop(layout, robot, a, p, wps[-1], frame_s)
            held, holds = {}, {}
        elif a.kind is ActionKind.PLACE:
            n0 = len(wps)
            # the first place of a trip: the other ply rides along
            mine = {g: f for g, f in held.items() if g not in carried}
            wps += _place(layout, robot, a, p, mine, bool(carried))
            held = {}
            for g in own:
                holds.pop(g, None)
            if carried:
                wps[n0:] = _carry_along(layout, robot, a, wps[n0:], carried, holds, frame_s)
                held = {g: wps[-1].contacts[g] for g in carried}
        else:
            wps += _return(robot, a, p, wps[-1])
    wps.sort(key=lambda w: w.t)
    return on_frames(wps, frame_s)


def on_frames(wps: list[Waypoint], frame_s: float | None) -> list[Waypoint]:
    """``wps`` (sorted) at the whole frames the rig keys them at, every real arm's leg (``min_s``) kept
    at least as long as its PTP needs: rounded to frames, a 0.79 s lift became 0.7 s and needed 1.28 x
    A2's acceleration. A leg that rounding would shorten ends a frame later instead; the next waypoints
    keep their order, so the delay is taken from the next dwell (the vacuum, the drape, the wait at
    home). Unchanged without ``frame_s`` or without a real arm's leg."""
    if frame_s is None or frame_s <= 0 or not any(w.min_s > 0 for w in wps):
        return wps

    def frames(s: float) -> int:
        return int(np.ceil(s / frame_s - 1e-9)) if s > 0 else 0

    ks: list[int] = []
    anchor, acc = 0, 0.0  # the last waypoint not passed through, and the legs' seconds since it
    for i, w in enumerate(wps):
        k = int(round(w.t / frame_s))
        through = _through(w)
        if ks:
            acc += w.min_s
            # a carry's through point only keeps the order: the rig keys the piece from rest to rest
            # on one profile (rig._run_keys), so only the piece's end must keep the piece's seconds;
            # rounding up every through point made the hover late by a frame each (the sample's P06 on
            # the KR 210 cell: 0.4 s, and its roll-down fell on the hover's instant)
            k = max(k, ks[-1]) if through else max(k, anchor + frames(acc))
        nxt = wps[i + 1] if i + 1 < len(wps) else None
        if w.label == "retreat" and w.min_s > 0 and nxt is not None and nxt.label == "home" and nxt.min_s > 0:
            # home is where the other robot may wait for this one (the plan's handshake): kept at its
            # frame, the return's legs end there, and what they lack is taken from the drape's hold
            k = min(k, int(round(nxt.t / frame_s)) - frames(nxt.min_s))
            short = ks[-1] + frames(w.min_s) - k
            if short > 0 and len(ks) > 1:
                ks[-1] = max(ks[-2], ks[-1] - short)
        ks.append(k)
        if not through:
            anchor, acc = k, 0.0
    return [replace(w, t=k * frame_s) for w, k in zip(wps, ks, strict=True)]


def _through(w: Waypoint) -> bool:
    """A real arm's carry point the arm passes through (a timed route's, not a piece's end)."""
    return w.label in ("transport", "clear") and not w.rest and w.min_s > 0


def _pick(robot: RobotLayout, a: PlanAction, p: Phases, path: str) -> list[Waypoint]:
    """A pick from the table: parked until it starts, approach, grip, vacuum, lift straight up."""
    t0, t1 = float(a.start_s), float(a.end_s)
    d = t1 - t0
    frm, to = _axis(a, robot)
    grips = _poses(a, "grips", robot, path)
    flat = dict.fromkeys(grips, 0.0)
    approach = {g: _shift(f, HOVER_M) for g, f in grips.items()}
    lifted = {g: _shift(f, LIFT_M, UP) for g, f in grips.items()}
    legs = p.legs or (0.0, 0.0, 0.0)
    return [
        Waypoint(t0, frm, label="park"),
        Waypoint(t0 + p.pick_hover * d, frm, approach, flat, "approach", min_s=legs[0]),
        Waypoint(t0 + p.pick_contact * d, frm, grips, flat, "grip", min_s=legs[1]),
        Waypoint(t0 + p.pick_dwell * d, frm, grips, flat, "vacuum"),
        Waypoint(t1, to, lifted, flat, "lift", min_s=legs[2]),
    ]


def _place(
    layout: Layout, robot: RobotLayout, a: PlanAction, p: Phases, held: dict[str, np.ndarray], riding: bool
) -> list[Waypoint]:
    """A place from the table (``held``: the frames the pick lifted, this ply's only; ``riding``: another
    ply rides along, :func:`_carry_along` adds it): transport to the hover over the drop, roll a wrap
    down crown first, bend to the drop, hold until the release at the action's end."""
    t0, t1 = float(a.start_s), float(a.end_s)
    d = t1 - t0
    to = _axis(a, robot)[1]
    drops = _poses(a, "drops", robot, str(layout.plan_path))
    radius = {q.gripper: q.bend_radius_mm for q in a.drops}
    bent = {g: (1000.0 / radius[g] if radius.get(g) else 0.0) for g in drops}
    # a ply wrapped around the mould is laid crown first: flat over the crown, then its ends
    # roll down the flanks (all the action's drops, both robots', define the wrap)
    every = {q.gripper: contact_frame(q) for q in a.drops}
    roll_all = wrap_roll(every)
    # a team carries the ply as one body: the path is planned over every gripper of the action, both
    # robots', and each robot follows its own grippers' part of it
    team = len(a.robots) > 1 and not riding
    # hover straight above the drop: along the normals, grippers on opposite flanks of the
    # mould would move apart and stretch a wrap-around ply before it touches down
    over = {
        g: _shift(roll_all[g][0] if roll_all else f, HOVER_M, UP)
        for g, f in (every if team else drops).items()
    }
    if team:
        held = _team_held(layout.document, a, over)
    elif not held:
        held = {g: _shift(f, LIFT_M, UP) for g, f in drops.items()}
    wps = _transport(robot, a, p, held, over, drops)
    if roll_all:
        wps += _roll_down(t0, d, p, to, {g: roll_all[g] for g in drops})
    down = p.legs[4] if p.legs and not roll_all else 0.0  # a real arm's PTP over -> drop
    # a real arm's roll is one run from the touch to the drop, at rest there (roll_times)
    rest = bool(p.legs) and bool(roll_all) and robot.model is not None
    wps.append(
        Waypoint(
            t0 + p.place_contact * d, to, drops, bent, "drop", team=len(a.robots) > 1, min_s=down, rest=rest
        )
    )
    wps.append(Waypoint(t1, to, drops, bent, "release"))
    return wps


def _transport(
    robot: RobotLayout,
    a: PlanAction,
    p: Phases,
    held: dict[str, np.ndarray],
    over: dict[str, np.ndarray],
    drops: dict[str, np.ndarray],
) -> list[Waypoint]:
    """From the lifted ply (``held``) off the shared table and over the tool to the hover (``over``).

    Off the table first: towards the drop and a little up, so the next robot's approach to the table
    (which starts now) finds it free. A robot carrying alone passes over its own side of the mould (a
    lane), clear of the other robot working on the crown; a team moves as one (its grippers keep their
    spacing). A real arm's lane bends only as far as the arm keeps its configuration along it
    (:func:`reach.holds_one_configuration`): the largest of :data:`LANE_SCALES` that does, else none.
    """
    t0, d = float(a.start_s), float(a.end_s) - float(a.start_s)
    frm, to = _axis(a, robot)
    if p.carry and robot.model is not None:
        return _timed_route(carry_route(robot, held, over, drops, frm, to, len(a.robots) == 1), t0, p.carry)
    flat = dict.fromkeys(drops, 0.0)
    held = {g: held.get(g, over[g]) for g in over}
    top, clear = _clearing(held, over)
    t_clear = min(CLEAR_S, 0.3 * p.place_over * d)
    start = Waypoint(t0, frm, {g: f for g, f in held.items() if g in drops}, flat, "transport")
    alone = len(a.robots) == 1
    scales = LANE_SCALES if alone else (0.0,)
    for scale in scales:
        bend = -robot.facing * (LANE_M * scale) if alone else np.zeros(3)
        timing = (t0, p.place_over, d, t_clear)
        carry_wps = _carry_path(clear, over, drops, bend, top, flat, timing, (frm, to))
        if (
            robot.model is None
            or scale == scales[-1]
            or reach.holds_one_configuration(robot, _sampled([start, *carry_wps]))
        ):
            break
    return [start, *carry_wps]


def _timed_route(route: list[Waypoint], t0: float, pieces: tuple[float, ...]) -> list[Waypoint]:
    """A real arm's carry route timed from ``t0``: each piece (:data:`CARRY_PIECE_ENDS`) as long as
    ``pieces`` says, its waypoints evenly spaced in it; every waypoint's ``min_s`` its share, so the
    frames the rig keys keep each piece at least that long (:func:`on_frames`)."""
    out = [replace(route[0], t=t0)]
    start, now = 0, t0
    for end, dur in zip(CARRY_PIECE_ENDS, pieces, strict=True):
        n = end - start
        for k in range(1, n + 1):
            out.append(replace(route[start + k], t=now + dur * k / n, min_s=dur / n))
        start, now = end, now + dur
    return out


def _roll_down(
    t0: float, d: float, p: Phases, to: float, roll: dict[str, list[np.ndarray]]
) -> list[Waypoint]:
    """A wrap laid crown first (``roll``: :func:`wrap_roll`'s frames of this robot's grippers): its middle
    touches at the place's ``place_touch``, then the ends roll down the flanks until its ``place_contact``."""
    flat = dict.fromkeys(roll, 0.0)
    out = []
    before = p.place_over
    for k in range(ROLL_STEPS):
        u = k / ROLL_STEPS
        share = p.place_touch + u * (p.place_contact - p.place_touch)
        out.append(
            Waypoint(
                t0 + share * d,
                to,
                {g: fr[k] for g, fr in roll.items()},
                flat,
                "touch" if k == 0 else "roll",
                # a real arm's roll keeps its planned spacing on whole frames (on_frames), so a hover
                # a frame late does not squeeze the descent and the roll into one key
                min_s=(share - before) * d if p.legs else 0.0,
            )
        )
        before = share
    return out


def _return(robot: RobotLayout, a: PlanAction, p: Phases, last: Waypoint) -> list[Waypoint]:
    """Back home from ``last`` (the release): straight up the way it came down, then the arm tucked in
    (home pose) before the long travel, so it is off the crown and on its own side."""
    t0, t1 = float(a.start_s), float(a.end_s)
    d = t1 - t0
    frm, to = _axis(a, robot)
    contacts = last.contacts
    # along the normal, a drop low on the near flank would pull the gripper back into the robot's own
    # base and fold the arm onto the tool
    retreat = {g: _shift(f, RETREAT_M, UP) for g, f in contacts.items()}
    flat = dict.fromkeys(contacts, 0.0)
    out = []
    legs = next((b[1:] for b in p.back if b[0] == robot.id), None)
    if contacts and legs is not None and 0.0 < legs[0] < d:
        # a real arm: up off the drop in its leg's time, then one synchronised PTP home (E1 included)
        out.append(Waypoint(t0 + legs[0], frm, retreat, flat, "retreat", last.passive, min_s=legs[0]))
        out.append(Waypoint(t1, to, label="home", min_s=legs[1]))
        return out
    if contacts:
        out.append(Waypoint(t0 + p.return_retreat * d, frm, retreat, flat, "retreat", last.passive))
        u = (p.return_tuck - p.return_retreat) / (1 - p.return_retreat)
        out.append(Waypoint(t0 + p.return_tuck * d, frm + u * (to - frm), label="tuck"))
    out.append(Waypoint(t1, to, label="home"))
    return out


def _team_held(plan: Plan, place: PlanAction, over: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Every gripper of a team's place, both robots', lifted off the table as the pick gripped it (one
    the pick did not grip starts at its hover). Each robot plans the carry from these same frames to the
    same hovers, so the team's path is one rigid body's: blended per robot, two pads turned by θ between
    table and mould pass d·cos(θ/2) apart (the sample's wraps P06, P21, turned 90°: 30 % closer at
    mid-transport, the ply hanging in a loop it never has in a real cell)."""
    pick = plan.action(ActionKind.PICK, place.ply)
    grips = {g.gripper: contact_frame(g) for g in (pick.grips if pick else ())}
    return {g: _shift(grips[g], LIFT_M, UP) if g in grips else hover for g, hover in over.items()}


def _hang(layout: Layout, robot: RobotLayout, ply: str | None, gripper: str) -> tuple[float, float]:
    """(how far ply ``ply`` hangs below its pad on ``gripper``, the pad's half diagonal), m; an empty
    gripper (``ply`` None) has nothing hanging from it."""
    pad = next(g for g in robot.grippers if g.id == gripper)
    half = 0.5 * float(np.hypot(pad.length_m, pad.width_m))
    pick = layout.document.action(ActionKind.PICK, ply)
    grip = next((g for g in (pick.grips if pick else ()) if g.gripper == gripper), None)
    if grip is None:
        return 0.0, half
    return carry.hang_m(layout.ply(ply).flat, contact_frame(grip), pad.length_m, pad.width_m), half


def _beside(active: np.ndarray, rotation: np.ndarray, state: carry.State) -> np.ndarray:
    """The passive gripper's pad frame beside the working pad ``active`` (:mod:`carry`), its own
    ``rotation`` (the pad turns on its mount: a carried ply neither twists nor tilts)."""
    off = carry.offset(state, active[:3, 2])
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = active[:3, 3] + (off if off is not None else carry.offset(state, UP))
    return m


def _drop_state(layout: Layout, robot: RobotLayout, drop: np.ndarray, ply, g_act: str, g_pas: str):
    """Where the passive gripper (holding ``ply``, or None) rides while the working one is at ``drop``."""
    hang, pad = _hang(layout, robot, ply, g_pas)
    return carry.drop_state(
        drop[:3, 3],
        drop[:3, 2],
        hang,
        pad,
        carry.slot_distance([g.id for g in robot.grippers], g_act, g_pas),
        robot.facing,
        robot.axis_dir,
        layout.tool_vertices,
        robot.span_max_m,
    )


DESCENT_STEPS = 4  # straight moves near the mould are keyed in this many steps (joint interpolation arcs)


def _straight(a: Waypoint, b: Waypoint, label: str, frame_s: float | None) -> list[Waypoint]:
    """Waypoints strictly between ``a`` and ``b`` along the straight line between their pad frames.

    The rig keys joint angles, and joints interpolated between two keys move the pads on an arc (a
    0.25 m descent onto the crown swung a pad 46 mm sideways, measured, dragging the ply it lays): up to
    ``DESCENT_STEPS`` keys along a move near the mould keep the pads on the line. The rig keys whole
    frames, so the steps stay 1.5 frames apart (closer, a step would take the frame of ``a`` or ``b``).
    """
    steps = DESCENT_STEPS
    if frame_s is not None and frame_s > 0:
        steps = min(steps, int((b.t - a.t) / (1.5 * frame_s)))
    out = []
    for k in range(1, steps):
        u = k / steps
        out.append(
            Waypoint(
                a.t + u * (b.t - a.t),
                a.carriage_m + u * (b.carriage_m - a.carriage_m),
                {g: _blend(a.contacts[g], b.contacts[g], u) for g in b.contacts},
                {g: (1 - u) * a.bend.get(g, 0.0) + u * b.bend.get(g, 0.0) for g in b.contacts},
                label,
                b.passive,
            )
        )
    return out


def _one_each(where: str, robot: RobotLayout, ply: str, working: dict, riding: dict) -> tuple[str, str]:
    if len(working) != 1 or len(riding) != 1:
        raise InputError(
            f"{where}: robot {robot.id} handles ply {ply} while holding another on "
            f"{', '.join(riding) or 'no gripper'}: two plies per trip are simulated with one gripper each"
        )
    return next(iter(working)), next(iter(riding))


def _second_pick(
    layout: Layout,
    robot: RobotLayout,
    a: PlanAction,
    p: Phases,
    carried: dict[str, np.ndarray],
    holds: dict,
) -> list[Waypoint]:
    """Pick a second ply while the first stays on its gripper (two plies per trip).

    The bar turns so the carried ply is on the robot's own side of the working gripper and the carrying
    pad is pulled up its mast (:mod:`carry`) before the working gripper comes down: the carried ply
    hangs beside and above the table's ply. The working gripper's approach, grip, vacuum and lift are
    those of a first pick.
    """
    grips = _poses(a, "grips", robot, str(layout.plan_path))
    g_act, g_pas = _one_each(str(layout.plan_path), robot, a.ply, grips, carried)
    grip, frame = grips[g_act], carried[g_pas]
    hang, _ = _hang(layout, robot, holds[g_pas], g_pas)
    slot = carry.slot_distance([g.id for g in robot.grippers], g_act, g_pas)
    state = (slot, carry.own_side_yaw(robot.facing), carry.rise_for(hang))

    def pair(f: np.ndarray) -> dict[str, np.ndarray]:
        return {g_act: f, g_pas: _beside(f, frame[:3, :3], state)}

    t0, t1 = float(a.start_s), float(a.end_s)
    d = t1 - t0
    frm, to = _axis(a, robot)
    flat = {g_act: 0.0, g_pas: 0.0}
    lifted = _shift(grip, LIFT_M, UP)
    ride = (g_pas,)
    return [
        Waypoint(t0, frm, {g_pas: frame}, {g_pas: 0.0}, "carry"),
        Waypoint(t0 + 0.5 * p.pick_hover * d, frm, pair(lifted), flat, "turn", ride),
        Waypoint(t0 + p.pick_hover * d, frm, pair(_shift(grip, HOVER_M)), flat, "approach", ride),
        Waypoint(t0 + p.pick_contact * d, frm, pair(grip), flat, "grip", ride),
        Waypoint(t0 + p.pick_dwell * d, frm, pair(grip), flat, "vacuum", ride),
        Waypoint(t1, to, pair(lifted), flat, "lift", ride),
    ]


def _carry_along(
    layout: Layout,
    robot: RobotLayout,
    a: PlanAction,
    wps: list[Waypoint],
    carried: dict[str, np.ndarray],
    holds: dict,
    frame_s: float | None = None,
) -> list[Waypoint]:
    """The first place of a trip (``wps``: its waypoints as for one ply) with the other ply riding along.

    From where the second pick left it (both pads level: the state is read off their positions), the
    carried gripper turns and rises during the transport to where its ply clears the tool beside the
    drop (:func:`carry.drop_state`), and stays there while the working gripper drapes and releases.
    """
    where = str(layout.plan_path)
    working = {g: f for g, f in wps[0].contacts.items() if g not in carried}
    g_act, g_pas = _one_each(where, robot, a.ply, working, carried)
    frame = carried[g_pas]
    start = carry.state_of(frame[:3, 3] - wps[0].contacts[g_act][:3, 3], wps[0].contacts[g_act][:3, 2])
    drop = next(w for w in wps if w.label == "drop").contacts[g_act]
    end = _drop_state(layout, robot, drop, holds[g_pas], g_act, g_pas)
    t_start = wps[0].t
    t_over = next(w.t for w in wps if w.label == "over")
    out = []
    for w in wps:
        u = float(np.clip((w.t - t_start) / (t_over - t_start), 0.0, 1.0)) if t_over > t_start else 1.0
        m = _beside(w.contacts[g_act], frame[:3, :3], carry.lerp(start, end, u))
        out.append(
            replace(w, contacts={**w.contacts, g_pas: m}, bend={**w.bend, g_pas: 0.0}, passive=(g_pas,))
        )
    k = next(i for i, w in enumerate(out) if w.label == "over")  # the descent onto the drop
    return [*out[: k + 1], *_straight(out[k], out[k + 1], "descend", frame_s), *out[k + 1 :]]


HOP_M = 0.1  # from one drop to the next the working gripper passes this far above the higher of the two


def _place_from_drop(
    layout: Layout, robot: RobotLayout, a: PlanAction, p: Phases, last: Waypoint, frame_s: float | None = None
) -> list[Waypoint]:
    """The second place of a trip: from the first ply's drop (``last``: its release) to this ply's drop.

    Both grippers retreat straight up off the mould within half the retract; then the carrying gripper
    becomes the working one and moves over its drop (the carriage travels the drop-to-drop distance)
    while the emptied gripper rides along beside it (:func:`carry.drop_state`), hovers, descends,
    bends to the drop and releases at the action's end — the planned drop-to-drop place.
    """
    where = str(layout.plan_path)
    drops = _poses(a, "drops", robot, where)
    others = {g: f for g, f in last.contacts.items() if g not in drops}
    g_act, g_emp = _one_each(where, robot, a.ply, drops, others)
    if g_act not in last.contacts:
        raise InputError(f"{where}: robot {robot.id} places ply {a.ply} from a drop without holding it")
    drop = drops[g_act]
    radius = next((q.bend_radius_mm for q in a.drops if q.gripper == g_act), None)
    t0, t1 = float(a.start_s), float(a.end_s)
    d = t1 - t0
    frm, to = _axis(a, robot)
    retract = layout.timing.retract_s if layout.timing is not None else 0.25 * d
    r = min(0.5 * retract / d, 0.5 * p.place_over) if d > 0 else 0.0
    flat = dict.fromkeys(last.contacts, 0.0)
    retreat = {g: _shift(f, RETREAT_M, UP) for g, f in last.contacts.items()}
    wps = [Waypoint(t0 + r * d, frm, retreat, flat, "retreat", last.passive)]
    wps = [*_straight(replace(last, t=max(last.t, t0)), wps[0], "leave", frame_s), *wps]
    s0, e0 = retreat[g_act], retreat[g_emp]
    start = carry.state_of(e0[:3, 3] - s0[:3, 3], s0[:3, 2])  # the carried pad is level
    end = _drop_state(layout, robot, drop, None, g_act, g_emp)  # an empty pad: nothing hangs from it
    over = _shift(drop, HOVER_M, UP)
    mid = _blend(s0, over, 0.5)
    mid[2, 3] = max(s0[2, 3], over[2, 3]) + HOP_M
    for k in range(1, TRANSPORT_STEPS + 1):
        u = k / TRANSPORT_STEPS
        cs = _path_point(s0, mid, over, u)
        em = _beside(cs, _blend(e0, over, u)[:3, :3], carry.lerp(start, end, u))
        wps.append(
            Waypoint(
                t0 + (r + u * (p.place_over - r)) * d,
                frm + u * (to - frm),
                {g_act: cs, g_emp: em},
                flat,
                "over" if k == TRANSPORT_STEPS else "transport",
                (g_emp,),
            )
        )
    at_drop = {g_act: drop, g_emp: _beside(drop, drop[:3, :3], end)}
    bent = {g_act: 1000.0 / radius if radius else 0.0, g_emp: 0.0}
    wps.append(Waypoint(t0 + p.place_contact * d, to, at_drop, bent, "drop", (g_emp,)))
    wps[-1:-1] = _straight(wps[-2], wps[-1], "descend", frame_s)
    wps.append(Waypoint(t1, to, at_drop, bent, "release", (g_emp,)))
    return wps


def ply_events(layout: Layout, settle_s: float = 1.0) -> dict[str, PlyEvents]:
    """Per ply of the plan: its timing, and until when its cloth is simulated before it is frozen."""
    plan = layout.document
    picks = {a.ply: a for a in plan.of_kind(ActionKind.PICK)}
    places = {a.ply: a for a in plan.of_kind(ActionKind.PLACE)}
    events: dict[str, PlyEvents] = {}
    ph = action_phases(layout)
    for ply in plan.plies:
        if ply not in picks or ply not in places:
            raise InputError(f"{layout.plan_path}: ply {ply} is not both picked and placed in the plan")
        pk, pl = picks[ply], places[ply]
        p0, p1 = float(pk.start_s), float(pk.end_s)
        q0, q1 = float(pl.start_s), float(pl.end_s)
        events[ply] = PlyEvents(
            ply=ply,
            robots=pk.robots,
            grippers=pk.grippers,
            pick_start=p0,
            grip=p0 + ph[ply].pick_contact * (p1 - p0),
            lift=p1,
            place_start=q0,
            over=q0 + ph[ply].place_over * (q1 - q0),
            contact=q0 + ph[ply].place_contact * (q1 - q0),
            release=q1,
            settle_until=q1 + settle_s,
        )
    return freeze_before_later(events, settle_s)


def freeze_before_later(events: dict[str, PlyEvents], settle_s: float) -> dict[str, PlyEvents]:
    """Freeze a ply before any later ply that lands after it starts to descend onto the tool (also the
    replayed programs' events, ``core.execution.replay_keys``)."""
    events = dict(events)
    ordered = sorted(events.values(), key=lambda e: e.release)
    for i, e in enumerate(ordered):
        later = [o.over for o in ordered[i + 1 :] if o.over > e.release]
        if later:
            until = min(e.settle_until, max(e.release + 0.25 * settle_s, min(later)))
            events[e.ply] = PlyEvents(**{**e.__dict__, "settle_until": until})
    return events
