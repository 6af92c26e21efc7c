"""The list-schedule decoder of the warm start: priorities (and options) -> a valid schedule, fast.

One decode places the plies one at a time, each at the earliest times that respect the table, the
robots, the dependencies and every spatial pair with the plies placed before it. The iterated greedy
(:mod:`.warm_start`) decodes hundreds of priority vectors, so what does not depend on them is indexed
once per :class:`~.jobs.ModelData` (:class:`Decoder`): each job's conflicting phase segments with their
offsets from the pick or the place and the ids of the segments they conflict with. A decode records the
intervals of the placed plies' segments by id and visits, per job, only those that are placed and do
not end before the job's earliest times, in the order the phase pairs list them (the pushes of a robot
waiting at the tool depend on that order).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass

from ...checks.phases import Phase, PhaseKey, segments
from .jobs import Job, ModelData, Timing, Timings
from .model import waits

#: what a conflicting phase segment is measured from: the pick (a hold), the place, or the place and the
#: robot's wait at the tool (a drape ends at the return's start, a return starts there)
_HOLD, _PLACED, _DRAPE, _RETURN = range(4)
_KIND = {Phase.HOLD: _HOLD, Phase.TRANSPORT: _PLACED, Phase.DRAPE: _DRAPE, Phase.RETURN: _RETURN}

#: a job's conflicting segment: (kind, robot's index in the job, start and end offsets in ticks, the
#: ids of the phase segments it conflicts with, in the order of the phase pairs)
_Segment = tuple[int, int, int, int, tuple[int, ...]]


def _push(start: int, length: int, busy: Iterable[tuple[int, int]]) -> int:
    """Earliest start >= ``start`` whose interval of ``length`` avoids every ``busy`` interval."""
    spans = sorted(busy)
    moved = True
    while moved:
        moved = False
        for s, e in spans:
            if start < e and s < start + length:
                start, moved = e, True
    return start


def _offsets(job: Job, phase: Phase, k: int, robot: str) -> tuple[int, int]:
    """Segment ``k``'s start and end from its reference (the place, or the place plus the robot's wait),
    as :meth:`Job.phase` measures them (a hold is the pick to the place: no offsets)."""
    if phase is Phase.HOLD:
        return 0, 0
    return job.phase(phase, k, robot, 0, 0)


@dataclass(frozen=True)
class Decoder:
    """The indexes of one :class:`ModelData` that every decode shares (build with :func:`decoder`)."""

    data: ModelData
    #: per (ply, option): its conflicting segments in the order of the job's phase keys
    segments: dict[tuple[str, int], tuple[_Segment, ...]]
    #: per (ply, option): its phase segments that conflict with some other, as (phase, k, robot, id)
    keyed: dict[tuple[str, int], tuple[tuple[Phase, int, str, int], ...]]
    ids: int
    #: per ply: the plies whose places its place may not overlap (region pairs)
    regions: dict[str, tuple[str, ...]]
    #: per (ply, option): (other ply, its option, its robot) whose axis span its place may not overlap
    axes: dict[tuple[str, int], tuple[tuple[str, int, str], ...]]
    #: whether a return may wait at the tool for the other robot (else only the place is delayed)
    may_wait: tuple[bool, ...]


def decoder(data: ModelData) -> Decoder:
    """Index ``data`` once for any number of decodes."""
    neighbours: dict[PhaseKey, list[PhaseKey]] = defaultdict(list)
    for ka, kb in data.phase_pairs:
        neighbours[ka].append(kb)
        neighbours[kb].append(ka)
    ids = {key: i for i, key in enumerate(neighbours)}
    segs: dict[tuple[str, int], tuple[_Segment, ...]] = {}
    keyed: dict[tuple[str, int], tuple[tuple[Phase, int, str, int], ...]] = {}
    for ply, jobs in data.jobs.items():
        for job in jobs:
            out, mine = [], []
            for i, r in enumerate(job.robots):
                for ph in Phase:
                    for k in range(segments(ph)):
                        key = (ply, job.option, r, ph, k)
                        if key in neighbours:
                            nbrs = tuple(ids[n] for n in neighbours[key])
                            out.append((_KIND[ph], i, *_offsets(job, ph, k, r), nbrs))
                            mine.append((ph, k, r, ids[key]))
            segs[ply, job.option] = tuple(out)
            keyed[ply, job.option] = tuple(mine)
    regions: dict[str, list[str]] = {p: [] for p in data.instance.plies}
    for a, b in data.region_pairs:
        regions[a].append(b)
        regions[b].append(a)
    axes: dict[tuple[str, int], list[tuple[str, int, str]]] = defaultdict(list)
    for ka, kb in data.axis_pairs:
        for (p, o, _r), other in ((ka, kb), (kb, ka)):
            axes[p, o].append(other)
    return Decoder(
        data,
        segs,
        keyed,
        len(ids),
        {p: tuple(v) for p, v in regions.items()},
        {k: tuple(v) for k, v in axes.items()},
        (False, True) if waits(data) and not data.axis_pairs else (False,),
    )


class _State:
    """One decode's placed plies and the time interval of each of their conflicting phase segments."""

    def __init__(self, dec: Decoder) -> None:
        self.dec = dec
        self.done: Timings = {}
        self.interval: list[tuple[int, int] | None] = [None] * dec.ids

    def place(self, t: Timing) -> None:
        job = t.job
        self.done[job.ply] = t
        for ph, k, r, i in self.dec.keyed[job.ply, job.option]:
            self.interval[i] = job.phase(ph, k, r, t.pick_start, t.place_start, t.wait_of(r))

    def busy(self, job: Job) -> list[tuple[int, int]]:
        """The place spans of placed plies that ``job``'s place (and axis span) may not overlap."""
        done = self.done
        out = [(done[o].place_start, done[o].place_end) for o in self.dec.regions[job.ply] if o in done]
        for q, oq, rq in self.dec.axes.get((job.ply, job.option), ()):
            other = done.get(q)
            if other is not None and other.job.option == oq:
                out.append((other.place_start, other.release(rq)))
        return out

    def times(self, job: Job, pick: int, ready: int) -> list[tuple[int, int, tuple[int, ...]]]:
        """Per way of waiting (:attr:`Decoder.may_wait`) the earliest (pick start, place start, waits)
        from ``pick`` and ``ready`` that respects every spatial pair with the plies placed so far."""
        busy = self.busy(job)
        length = job.place + (job.tail if self.dec.data.axis_pairs else 0)
        place = _push(ready, length, busy)
        interval = self.interval
        active = []
        for kind, ri, s, e, nbrs in self.dec.segments[job.ply, job.option]:
            # the pick, the place and the waits only grow: an interval that ends before a segment's
            # earliest start can never meet it (dropping it changes no push)
            low = pick if kind == _HOLD else place + s
            ivs = [iv for n in nbrs if (iv := interval[n]) is not None and iv[1] > low]
            if ivs:
                active.append((kind, ri, s, e, ivs))
        return [_fixed_point(job, pick, place, length, busy, active, w) for w in self.dec.may_wait]


def _fixed_point(
    job: Job,
    pick: int,
    place: int,
    length: int,
    busy: list[tuple[int, int]],
    active: list[tuple[int, int, int, int, list[tuple[int, int]]]],
    wait: bool,
) -> tuple[int, int, tuple[int, ...]]:
    """Push the pick, the place and (``wait``) the robots' waits at the tool until no segment meets a
    blocked interval: a conflicting hold delays the pick, a conflicting return the return (``wait``: the
    robot waits at the tool) or else the place, any other phase the place. The pushes follow the order
    of the job's phase keys and of the pairs: with waits the result depends on it."""
    waits = [0] * len(job.robots)
    while True:
        moved = False
        for kind, ri, s, e, ivs in active:
            for x, y in ivs:
                if kind == _HOLD:
                    a, b = pick, place
                elif kind == _PLACED:
                    a, b = place + s, place + e
                elif kind == _DRAPE:
                    a, b = place + s, place + e + waits[ri]
                else:
                    a = place + waits[ri] + s
                    b = a - s + e
                if a < y and x < b:
                    if kind == _HOLD:
                        pick = y
                        place = max(place, pick + job.pick)
                    elif kind == _RETURN and wait:
                        waits[ri] += y - a
                    else:
                        place += y - a
                    moved = True
        if not moved:
            new = _push(place, length, busy)
            if new == place:
                return pick, place, tuple(waits) if any(waits) else ()
            place = new


def _trip_place(data: ModelData, done: Timings, ply: str, length: int, ready: int) -> int:
    """Earliest place start >= ``ready`` of ``length`` ticks avoiding the region pairs' placed plies."""
    busy = []
    for a, b in data.region_pairs:
        other = b if a == ply else a if b == ply else None
        if other in done:
            busy.append((done[other].place_start, done[other].place_end))
    return _push(ready, length, busy)


def _best_trip(
    data: ModelData,
    done: Timings,
    waiting: dict[str, set[str]],
    ply: str,
    job: Job,
    table: int,
    free: dict[str, int],
    partner: str | None = None,
) -> tuple[Timing, Timing] | None:
    """The trip of ``ply`` (with ``job``) and an eligible partner (only ``partner`` if given) that frees
    the robot soonest per ply of work, if it beats handling ``ply`` alone and the partner next (None: no
    such trip)."""
    if data.phase_pairs or data.axis_pairs:  # trips are off with these rules (core.analysis.trips)
        return None
    best, best_key = None, None
    for t in data.trips:
        for first_a in (True, False):
            f, of, s, os_ = (
                (t.a, t.option_a, t.b, t.option_b) if first_a else (t.b, t.option_b, t.a, t.option_a)
            )
            if ply not in (f, s) or (f if ply == s else s) in done:
                continue
            other = f if ply == s else s
            if partner is not None and other != partner:
                continue
            # a planned partner comes from the trip cover, whose option may be the twin gripper of
            # the one the model kept for this pair (same durations): the pair's own options apply
            mine = (f, of) if ply == f else (s, os_)
            if (partner is None and (ply, job.option) != mine) or waiting[other] - {ply}:
                continue
            jf = next(j for j in data.jobs[f] if j.option == of)
            js = next(j for j in data.jobs[s] if j.option == os_)
            p1 = max(table, free[t.robot])
            p2 = p1 + (jf.pick if ply == f else js.pick)
            picks = {ply: p1, other: p2}
            end_picks = p2 + (js.pick if ply == f else jf.pick)
            ready_f = max([end_picks] + [done[b].place_end for b in data.preds[f] if b in done])
            if any(b not in done for b in data.preds[f]):
                continue
            lf = _trip_place(data, done, f, jf.place, ready_f)
            tf = Timing(jf, picks[f], lf, returns=False)
            ready_s = max([tf.place_end] + [done[b].place_end for b in data.preds[s] if b in done])
            if any(b not in done and b != f for b in data.preds[s]):
                continue
            second, real = (t.second_ab, t.second_ab_s) if first_a else (t.second_ba, t.second_ba_s)
            ls = _trip_place(data, {**done, f: tf}, s, second, ready_s)
            ts = Timing(js, picks[s], ls, place=second, after=f, place_s=real)
            alone = jf.pick + jf.place + jf.returns[0] + js.pick + js.place + js.returns[0]
            saved = alone - (ts.release(t.robot) - p1)
            key = (-saved, ts.release(t.robot))
            if saved > 0 and (best_key is None or key < best_key):
                best, best_key = (tf, ts), key
    return best


def list_schedule(
    data: ModelData,
    priority: dict[str, float] | None = None,
    options: dict[str, int] | None = None,
    window: int | None = None,
    trips: bool = False,
    planned: dict[str, str] | None = None,
    *,
    dec: Decoder | None = None,
) -> Timings:
    """Greedy schedule, one ply at a time, each with its earliest-finishing allowed job.

    ``trips``: a ply may take a ready partner along (the greedy pairing); ``planned``: ply -> the
    partner to try first (the trip cover's pairs, core.planning.bounds.trip_cover).

    ``window=None``: serial — the eligible ply of highest priority next. ``window=w`` (ticks): dispatch —
    among the eligible plies whose pick could start within ``w`` of the earliest possible pick, the one
    of highest priority (the table and the robots never wait for a ply that is not ready yet).
    A ply is eligible once all its predecessors are picked, so the greedy never deadlocks.
    ``dec``: ``data``'s :func:`decoder`, when the caller decodes many times (built here if not given).
    """
    if dec is None:
        dec = decoder(data)
    elif dec.data is not data:
        raise ValueError("the decoder was built for another ModelData")
    inst = data.instance
    priority = priority or {}
    rank = {p: i for i, p in enumerate(inst.plies)}
    free = dict.fromkeys(inst.robots, 0)
    table = 0
    state = _State(dec)
    done = state.done
    waiting = {p: set(data.preds[p]) for p in inst.plies}

    def allowed(ply: str) -> list[Job]:
        jobs = data.jobs[ply]
        if options and ply in options and any(j.option == options[ply] for j in jobs):
            return [j for j in jobs if j.option == options[ply]]
        return list(jobs)

    def key(p: str) -> tuple[float, int]:
        return priority.get(p, 0.0), -rank[p]

    while len(done) < len(inst.plies):
        eligible = [p for p in inst.plies if p not in done and not waiting[p]]
        if planned:  # a planned trip waits until both of its plies are ready (unless nothing else is)
            eligible = [
                p for p in eligible if p not in planned or planned[p] in done or not waiting[planned[p]] - {p}
            ] or eligible
        if window is None:
            ply = max(eligible, key=key)
        else:
            start = {p: min(max(table, *(free[r] for r in j.robots)) for j in allowed(p)) for p in eligible}
            first = min(start.values())
            ply = max((p for p in eligible if start[p] <= first + window), key=key)
        best: Timing | None = None
        for job in allowed(ply):
            pick = max(table, *(free[r] for r in job.robots))
            ready = max([pick + job.pick] + [done[b].place_end for b in data.preds[ply]])
            for p, ls, w in state.times(job, pick, ready):
                t = Timing(job, p, ls, wait=w)
                if best is None or (t.end, t.place_end) < (best.end, best.place_end):
                    best = t
        assert best is not None
        pair = None
        if planned and ply in planned and data.trips:
            pair = _best_trip(data, done, waiting, ply, best.job, table, free, planned[ply])
        if pair is None and trips and data.trips:
            pair = _best_trip(data, done, waiting, ply, best.job, table, free)
        if pair is not None:
            for t in pair:
                state.place(t)
                for p in waiting:
                    waiting[p].discard(t.job.ply)
            table = max(t.pick_start + t.job.pick for t in pair)
            free[pair[1].job.robots[0]] = pair[1].release(pair[1].job.robots[0])
            continue
        state.place(best)
        table = best.pick_start + best.job.pick
        for r in best.job.robots:
            free[r] = best.release(r)
        for p in waiting:
            waiting[p].discard(ply)
    return done
