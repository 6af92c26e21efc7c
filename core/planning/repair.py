"""Repair a plan whose motion collided: keep its choices, delay just what met (``plyteam plan --verify``).

A re-plan with the pairs the motion check found is free to move every other ply, and at 80 plies and
more it keeps moving the next phases into the same places, so the closed loop used to end at one ply
at a time. A cell operator would rather keep the plan and hold back the robot that came second. That
is what :func:`repair` does: the same options, the same order of each robot's actions, the picks at
the table, every precedence, shared region and axis rule kept the way the plan had them, and each
pair of phases that collided (``Instance.phase_conflicts``) run one after the other, in the order they
started or, where the other order ends the plan sooner, in that one, a motion-check frame
(:data:`MARGIN_S`) apart. Picks are first moved just in time (:func:`late_picks`). Actions are only
delayed, never moved earlier, so what the plan separated stays separated.

The rules are difference constraints between action starts (``s_v >= s_u + w``), solved by longest
paths from the plan's own starts. A pair whose order would close a cycle (the robot that started first
must wait for a ply the other one has to lay first) is turned round; when neither order fits, the
repair raises :class:`Unrepairable` and the loop re-plans instead. The result passes the same independent schedule
and spatial checks as every planner's (:func:`core.checks.schedule_check.check_schedule`,
:func:`core.checks.conflicts.spatial_violations`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from itertools import combinations

from ..checks.conflicts import axis_conflicts, regions_conflict, spatial_violations
from ..checks.phases import Phase
from ..checks.schedule_check import check_schedule
from ..checks.workspace import ROUNDING_S, enforced, phase_conflicts
from ..model.instance import Instance
from ..model.kinds import ActionKind
from ..model.schedule import EPS, Action, Schedule

#: one frame of the full simulation's defaults (20× time scale at 24 fps): keyframes sit on whole frames,
#: so a phase may show up to half a frame late and the next one half a frame early
MARGIN_S = 20.0 / 24


@dataclass(frozen=True)
class _Span:
    """One robot's phase as two action starts plus offsets: [s[start] + a, s[end] + b]."""

    start: int
    a: float
    end: int
    b: float
    robot: str
    what: str = ""


class _Graph:
    """Difference constraints s[v] >= s[u] + w over action starts, solved incrementally."""

    def __init__(self, lower: list[float]) -> None:
        self.s = list(lower)
        self.out: list[list[tuple[int, float]]] = [[] for _ in lower]

    def copy(self) -> _Graph:
        g = _Graph(self.s)
        g.out = [list(e) for e in self.out]
        return g

    def add(self, u: int, v: int, w: float) -> bool:
        """Add the edge and restore every constraint; False (and nothing changed) on a cycle."""
        if self.s[v] >= self.s[u] + w - EPS:
            self.out[u].append((v, w))
            return True
        saved = list(self.s)
        self.out[u].append((v, w))
        count = [0] * len(self.s)
        self.s[v] = self.s[u] + w
        queue, queued = deque([v]), {v}
        while queue:
            x = queue.popleft()
            queued.discard(x)
            count[x] += 1
            if count[x] > len(self.s):  # relaxed more often than there are nodes: a positive cycle
                self.out[u].pop()
                self.s = saved
                return False
            for y, wy in self.out[x]:
                if self.s[y] < self.s[x] + wy - EPS:
                    self.s[y] = self.s[x] + wy
                    if y not in queued:
                        queue.append(y)
                        queued.add(y)
        return True


def _phases(
    instance: Instance, actions: list[Action], index: dict[tuple, int]
) -> dict[tuple[str, str], list[_Span]]:
    """(ply, phase) -> the spans of each robot doing it, as core.checks.workspace.timed_phases splits them.
    ``index``: (kind, ply, robots) -> position in ``actions``."""
    out: dict[tuple[str, str], list[_Span]] = {}
    for i, a in enumerate(actions):
        if a.kind is not ActionKind.PLACE or a.ply is None or a.option is None:
            continue
        opt = instance.option(a.ply, a.option)
        pick = index[("pick", a.ply, a.robots)]
        mid = a.duration_s if opt.transport_s is None else min(a.duration_s, opt.transport_s)
        for r in a.robots:
            ret = index[("return", a.ply, (r,))]
            for ph, span in (
                (Phase.HOLD, _Span(pick, 0.0, i, 0.0, r)),
                (Phase.TRANSPORT, _Span(i, 0.0, i, mid, r)),
                (Phase.DRAPE, _Span(i, mid, ret, 0.0, r)),
                (Phase.RETURN, _Span(ret, 0.0, ret, actions[ret].duration_s, r)),
            ):
                out.setdefault((a.ply, str(ph)), []).append(replace(span, what=f"{r}'s {ph} of {a.ply}"))
    return out


def _when(span: _Span, s: list[float]) -> tuple[float, float]:
    return s[span.start] + span.a, s[span.end] + span.b


def late_picks(schedule: Schedule) -> Schedule:
    """``schedule`` with every pick as late as its place and the table allow.

    A left-shifted plan picks a ply as soon as the table and the robot are free, and the robot then
    holds it at the shared table until it may place it (measured: the 120-ply half cone's parallel plan,
    R2 holding S032 for 46 s while R1 picked, placed and came back for two more plies beside it; the
    holds met). Picked just in time, the robot waits parked instead and only holds the ply until its
    place. Latest place first, each pick moves into the latest free table time that ends by its place
    and starts no earlier than it did (the table's other picks, moved or not yet, stay clear of it), so
    it may pass picks of the other robot; nothing else moves. Every rule the plan kept still holds: the
    robot was idle or holding between its pick and its place, the table holds one ply at a time, and a
    hold only gets shorter. One ply per trip only (a second pick of a trip has to follow the first).
    """
    if any(a.from_ply is not None for a in schedule.actions):
        return schedule
    place = {(a.ply, a.robots): a for a in schedule.actions if a.kind is ActionKind.PLACE}
    picks = [a for a in schedule.actions if a.kind is ActionKind.PICK]
    busy = {id(a): (a.start_s, a.end_s) for a in picks}
    latest = lambda a: place[(a.ply, a.robots)].start_s if (a.ply, a.robots) in place else a.end_s  # noqa: E731
    for a in sorted(picks, key=latest, reverse=True):
        others = sorted((v for k, v in busy.items() if k != id(a)), key=lambda v: -v[1])
        end = latest(a)
        for s0, e0 in others:  # latest first: step back past every pick that overlaps the slot
            if s0 < end - EPS and e0 > end - a.duration_s + EPS:
                end = s0
        if end - a.duration_s >= a.start_s - EPS:
            busy[id(a)] = (end - a.duration_s, end)
    out = tuple(
        replace(a, start_s=busy[id(a)][0], end_s=busy[id(a)][1]) if a.kind is ActionKind.PICK else a
        for a in schedule.actions
    )
    return replace(schedule, actions=out)


class Unrepairable(Exception):
    """Why the plan cannot be repaired by delays alone (the loop re-plans instead)."""


def repair(instance: Instance, schedule: Schedule) -> Schedule:
    """``schedule`` with its actions delayed until every rule of ``instance`` holds.

    Kept from ``schedule``: the options, each robot's order of actions, and the order of every two
    picks, phases, places or moves a rule keeps apart (precedence, shared regions, axis
    spans, the workspace rule when enforced, the verified phase pairs) where that order still fits;
    where two such phases overlap in ``schedule`` (what the motion check just found), whichever order
    ends the plan sooner.
    Picks are first moved as late as their places and the table allow (:func:`late_picks`).
    Raises :class:`Unrepairable` with the reason where delays cannot do it.
    """
    if any(a.from_ply is not None for a in schedule.actions):
        raise Unrepairable("two-ply trips share a drop between places: not modelled by the repair")
    actions = sorted(late_picks(schedule).actions, key=lambda a: (a.start_s, a.end_s))
    start0 = [a.start_s for a in actions]
    index = {(a.kind, a.ply, a.robots): i for i, a in enumerate(actions)}
    if len(index) != len(actions):
        raise Unrepairable("a ply is handled twice by the same robots")
    g = _firm(instance, actions, start0)
    pairs = _kept_apart(instance, actions, index)
    # two ways to order: keep first what the plan had apart (the least change), or first put in order
    # what just met, turning round what the plan had apart where that closes a cycle; the shorter wins
    best: Schedule | None = None
    why = ""
    for overlaps_last in (True, False):
        try:
            trial = _ordered(g.copy(), pairs, actions, start0, overlaps_last)
            out = tuple(
                replace(a, start_s=trial.s[i], end_s=trial.s[i] + a.duration_s) for i, a in enumerate(actions)
            )
            repaired = Schedule(schedule.approach, out, planner=dict(schedule.planner)).sorted()
            problems = check_schedule(instance, repaired) + spatial_violations(instance, repaired)
            if problems:
                raise Unrepairable(f"the delayed plan breaks a rule: {problems[0]}")
        except Unrepairable as e:
            why = why or str(e)
            continue
        if best is None or repaired.makespan_s < best.makespan_s - EPS:
            best = repaired
    if best is None:
        raise Unrepairable(why)
    return best


def _firm(instance: Instance, actions: list[Action], start0: list[float]) -> _Graph:
    """What the schedule itself is made of: each robot's lane and the precedence of places."""
    g = _Graph(start0)
    lanes: dict[str, list[int]] = {}
    for i, a in enumerate(actions):
        for r in a.robots:
            lanes.setdefault(r, []).append(i)
    firm = [
        (u, v, actions[u].duration_s) for lane in lanes.values() for u, v in zip(lane, lane[1:], strict=False)
    ]
    place = {a.ply: i for i, a in enumerate(actions) if a.kind is ActionKind.PLACE}
    for before, later in instance.precedence:
        if before in place and later in place:
            firm.append((place[before], place[later], actions[place[before]].duration_s))
    for u, v, w in firm:
        if not g.add(u, v, w):
            raise Unrepairable("the plan's own lanes and precedence do not fit together")
    return g


def _kept_apart(
    instance: Instance, actions: list[Action], index: dict[tuple, int]
) -> list[tuple[_Span, _Span, float]]:
    """The rules that keep two spans apart (each a pair of spans and the margin between them)."""
    place = {a.ply: i for i, a in enumerate(actions) if a.kind is ActionKind.PLACE}
    pairs: list[tuple[_Span, _Span, float]] = []
    # the table holds one ply at a time: picks one after another, in the plan's order unless a pair
    # that met needs a robot's pick moved behind the other's (two holds at the table, the one picked
    # first waiting for a ply the other lays)
    picks = [
        _Span(i, 0.0, i, a.duration_s, "", f"the pick of {a.ply}")
        for i, a in enumerate(actions)
        if a.kind is ActionKind.PICK
    ]
    pairs += [(x, y, 0.0) for x, y in combinations(picks, 2)]
    spans = _phases(instance, actions, index)
    for c in instance.phase_conflicts:
        for x in spans.get((c.a, str(c.phase_a)), []):
            for y in spans.get((c.b, str(c.phase_b)), []):
                if x.robot != y.robot:
                    pairs.append((x, y, MARGIN_S))
    if enforced(instance):
        chosen = {(a.ply, a.option) for a in actions if a.kind is ActionKind.PICK}
        for (pa, _oa, ra, pha, _k), (pb, _ob, rb, phb, _j) in phase_conflicts(instance, chosen):
            pairs += [
                (x, y, 0.0)
                for x in spans.get((pa, str(pha)), [])
                for y in spans.get((pb, str(phb)), [])
                if x.robot == ra and y.robot == rb
            ]
    for p, q in combinations(sorted(place), 2):
        u, v = actions[place[p]], actions[place[q]]
        if not set(u.robots) & set(v.robots) and regions_conflict(instance, p, q):
            pairs.append(
                (
                    _Span(place[p], 0.0, place[p], u.duration_s, ""),
                    _Span(place[q], 0.0, place[q], v.duration_s, "-"),
                    0.0,
                )
            )
    for c in axis_conflicts(instance):
        ia, ib = place.get(c.a), place.get(c.b)
        if ia is None or ib is None or actions[ia].option != c.option_a or actions[ib].option != c.option_b:
            continue
        ra, rb = index.get(("return", c.a, (c.robot_a,))), index.get(("return", c.b, (c.robot_b,)))
        if ra is None or rb is None:
            continue
        pairs.append(
            (
                _Span(ia, 0.0, ra, actions[ra].duration_s, c.robot_a),
                _Span(ib, 0.0, rb, actions[rb].duration_s, c.robot_b),
                0.0,
            )
        )
    return pairs


def _ordered(
    trial: _Graph,
    pairs: list[tuple[_Span, _Span, float]],
    actions: list[Action],
    start0: list[float],
    overlaps_last: bool,
) -> _Graph:
    """``trial`` with every pair ordered: apart first where the plan had them apart (consistent with it:
    no cycle), then the overlaps, or the overlaps first (``overlaps_last`` False)."""

    def order(x: _Span, y: _Span) -> tuple[_Span, _Span]:
        wx, wy = _when(x, start0), _when(y, start0)
        return (x, y) if (wx[0], wx[1]) <= (wy[0], wy[1]) else (y, x)

    def overlap(x: _Span, y: _Span) -> bool:
        (a0, a1), (b0, b1) = _when(x, start0), _when(y, start0)
        return min(a1, b1) - max(a0, b0) > ROUNDING_S

    durations = [a.duration_s for a in actions]
    pairs.sort(key=lambda p: (overlap(p[0], p[1]) == overlaps_last, _when(p[0], start0)[0]))
    for x, y, margin in pairs:
        first, second = order(x, y)
        if overlap(x, y):  # what met: whichever order ends sooner (greedy), else the other
            shorter = _shorter(trial, [(first, second, margin), (second, first, margin)], durations)
            if shorter is None:
                raise Unrepairable(f"{_name(actions, x)} and {_name(actions, y)} fit in neither order")
            trial = shorter
            continue
        tries = [(first, second, margin), (first, second, 0.0), (second, first, margin)]
        if not any(trial.add(u.end, v.start, u.b - v.a + m) for u, v, m in tries):
            raise Unrepairable(f"{_name(actions, x)} and {_name(actions, y)} fit in neither order")
    return trial


def _shorter(g: _Graph, orders: list[tuple[_Span, _Span, float]], durations: list[float]) -> _Graph | None:
    """``g`` with the one of ``orders`` (first, second, margin) that ends the plan soonest; None if none
    fits. Kept as the plan had it on a tie."""
    best: tuple[float, _Graph] | None = None
    for u, v, m in orders:
        trial = g.copy()
        if trial.add(u.end, v.start, u.b - v.a + m):
            end = max(s + d for s, d in zip(trial.s, durations, strict=True))
            if best is None or end < best[0] - EPS:
                best = (end, trial)
    return None if best is None else best[1]


def _name(actions: list[Action], span: _Span) -> str:
    a = actions[span.start]
    return span.what or f"{'+'.join(a.robots)}'s {a.kind} of {a.ply}"
