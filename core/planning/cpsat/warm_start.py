"""Warm start of the CP-SAT search: list schedules under several priority rules and an iterated greedy.

The best one gives the model its horizon and its complete hint, and it is the answer when CP-SAT has
nothing better within the time limit: valid by construction (every rule of the model is respected).
"""

from __future__ import annotations

import random
import time
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass

from ...checks.workspace import Phase, PhaseKey, segments
from ...model.kinds import ActionKind
from ...model.schedule import Schedule
from ..bounds import TripCover, balanced_assignment, tails
from .jobs import TICKS_PER_S, Job, ModelData, Timing, Timings, makespan
from .model import waits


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


def _place_time(data: ModelData, done: Timings, job: Job, ready: int) -> int:
    """Earliest place start >= ``ready`` that respects region and axis pairs with placed plies."""
    start = ready
    while True:
        busy = []
        for a, b in data.region_pairs:
            other = b if a == job.ply else a if b == job.ply else None
            if other in done:
                busy.append((done[other].place_start, done[other].place_end))
        for ka, kb in data.axis_pairs:
            for (p, o, _r), (q, oq, rq) in ((ka, kb), (kb, ka)):
                if p == job.ply and o == job.option and q in done and done[q].job.option == oq:
                    busy.append((done[q].place_start, done[q].release(rq)))
        length = job.place + (job.tail if data.axis_pairs else 0)
        new = _push(start, length, busy)
        if new == start:
            return start
        start = new


def _phase_index(data: ModelData) -> dict[PhaseKey, list[PhaseKey]]:
    index: dict[PhaseKey, list[PhaseKey]] = defaultdict(list)
    for ka, kb in data.phase_pairs:
        index[ka].append(kb)
        index[kb].append(ka)
    return index


def _times(
    data: ModelData,
    done: Timings,
    job: Job,
    pick: int,
    ready: int,
    index: dict[PhaseKey, list[PhaseKey]],
    wait: bool = False,
) -> tuple[int, int, tuple[int, ...]]:
    """Earliest (pick start, place start) from ``pick`` and ``ready`` that respects every spatial pair
    with the plies scheduled so far, and each robot's wait at the tool: a conflicting hold delays the
    pick, a conflicting return the return (``wait``: the robot waits at the tool) or else the place, any
    other phase the place."""
    place = _place_time(data, done, job, ready)
    waits = dict.fromkeys(job.robots, 0)
    keys = [(job.ply, job.option, r, ph, k) for r in job.robots for ph in Phase for k in range(segments(ph))]
    while True:
        moved = False
        for key in keys:
            for q, oq, rq, pq, kq in index.get(key, ()):
                other = done.get(q)
                if other is None or other.job.option != oq:
                    continue
                x, y = other.job.phase(pq, kq, rq, other.pick_start, other.place_start, other.wait_of(rq))
                a, b = job.phase(key[3], key[4], key[2], pick, place, waits[key[2]])
                if a < y and x < b:
                    if key[3] is Phase.HOLD:
                        pick = y
                        place = max(place, pick + job.pick)
                    elif key[3] is Phase.RETURN and wait:
                        waits[key[2]] += y - a
                    else:
                        place += y - a
                    moved = True
        if not moved:
            new = _place_time(data, done, job, place)
            if new == place:
                w = tuple(waits[r] for r in job.robots)
                return pick, place, w if any(w) else ()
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
) -> Timings:
    """Greedy schedule, one ply at a time, each with its earliest-finishing allowed job.

    ``trips``: a ply may take a ready partner along (the greedy pairing); ``planned``: ply -> the
    partner to try first (the trip cover's pairs, core.planning.bounds.trip_cover).

    ``window=None``: serial — the eligible ply of highest priority next. ``window=w`` (ticks): dispatch —
    among the eligible plies whose pick could start within ``w`` of the earliest possible pick, the one
    of highest priority (the table and the robots never wait for a ply that is not ready yet).
    A ply is eligible once all its predecessors are picked, so the greedy never deadlocks.
    """
    inst = data.instance
    priority = priority or {}
    rank = {p: i for i, p in enumerate(inst.plies)}
    free = dict.fromkeys(inst.robots, 0)
    table = 0
    done: Timings = {}
    waiting = {p: set(data.preds[p]) for p in inst.plies}
    index = _phase_index(data)
    # where the model lets a robot wait at the tool, a return may wait for the other robot to pass
    # instead of the place (the axis model's spans would have to grow with the wait: not there)
    may_wait = (False, True) if waits(data) and not data.axis_pairs else (False,)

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
            for wait in may_wait:
                p, ls, w = _times(data, done, job, pick, ready, index, wait)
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
                done[t.job.ply] = t
                for p in waiting:
                    waiting[p].discard(t.job.ply)
            table = max(t.pick_start + t.job.pick for t in pair)
            free[pair[1].job.robots[0]] = pair[1].release(pair[1].job.robots[0])
            continue
        done[ply] = best
        table = best.pick_start + best.job.pick
        for r in best.job.robots:
            free[r] = best.release(r)
        for p in waiting:
            waiting[p].discard(ply)
    return done


@dataclass(frozen=True)
class _Candidate:
    timing: Timings
    priority: dict[str, float]
    window: int | None
    options: dict[str, int] | None  # options the rule fixed (None: free)
    label: str
    trips: bool = False  # greedy two-ply trips
    planned: dict[str, str] | None = None  # the trip cover's pairs, tried first


def best_list_schedule(
    data: ModelData,
    seed: Schedule | None = None,
    budget_s: float = 0.0,
    balanced: dict[str, int] | None = None,
    good_enough: int = 0,
    cover: TripCover | None = None,
) -> tuple[Timings, str]:
    """The best of a few priority rules (and of replaying the seed's pick order and options, and of the
    trip cover's options and pairs), then improved by random priority swaps for up to ``budget_s`` or
    until the makespan is ``good_enough``."""
    inst = data.instance
    rules = _rules(data)
    candidates = _rule_candidates(data, rules)
    if seed is not None:
        candidates += _seed_candidates(data, seed)
    if balanced is None:
        _, balanced = balanced_assignment(inst)
    if balanced:
        candidates += _balanced_candidates(data, rules, balanced)
    if cover is not None and cover.trips and data.trips:
        candidates += _cover_candidates(data, rules, cover)
    # the best candidate of each family (with and without the trip cover's pairs) is improved, the
    # budget split between them: the two search different neighbourhoods (planned pairs or greedy ones)
    families = [[c for c in candidates if (c.planned is not None) == f] for f in (False, True)]
    starts = sorted((min(f, key=lambda c: makespan(c.timing)) for f in families if f), key=_length)
    timing, label = starts[0].timing, starts[0].label
    for start in starts:
        if budget_s <= 0 or makespan(timing) <= good_enough:
            break
        better, tries = _perturb(
            data,
            start.timing,
            start.priority,
            budget_s / len(starts),
            start.options,
            start.window,
            good_enough,
            max_tries=1500 // len(starts),
            trips=start.trips,
            planned=start.planned,
        )
        if makespan(better) < makespan(timing):
            timing, label = better, f"{start.label}, improved by {tries} priority swaps"
    return timing, label


#: (label, window) of the list schedules: one robot action at a time, or dispatched within a window
_MODES = (("serial", None), ("dispatch", 0), ("dispatch 5 s", 5 * TICKS_PER_S))


def _rules(data: ModelData) -> dict[str, dict[str, float]]:
    """The priority rules, by name: the plybook's order, the longest tail, teams first or last."""
    inst = data.instance
    tail = tails(inst)
    team = {p: float(all(len(j.robots) > 1 for j in data.jobs[p])) for p in inst.plies}
    return {
        "plybook order": {p: -i for i, p in enumerate(inst.plies)},
        "longest tail": dict(tail),
        "teams first": {p: team[p] * 1e9 + tail[p] for p in inst.plies},
        "teams last": {p: -team[p] * 1e9 + tail[p] for p in inst.plies},
    }


def _rule_candidates(data: ModelData, rules: dict[str, dict[str, float]]) -> list[_Candidate]:
    trip_modes = (False, True) if data.trips else (False,)
    return [
        _Candidate(
            list_schedule(data, prio, window=w, trips=tr),
            prio,
            w,
            None,
            f"list schedule ({name}, {mode}{', two-ply trips' if tr else ''})",
            tr,
        )
        for name, prio in rules.items()
        for mode, w in _MODES
        for tr in trip_modes
    ]


def _seed_candidates(data: ModelData, seed: Schedule) -> list[_Candidate]:
    """The seed's pick order and options replayed (none if the seed does not pick every ply)."""
    inst = data.instance
    n = len(inst.plies)
    picks = sorted(
        (a for a in seed.actions if a.kind is ActionKind.PICK and a.ply in inst.plies),
        key=lambda a: a.start_s,
    )
    if len(picks) != n:
        return []
    prio = {a.ply: float(n - i) for i, a in enumerate(picks)}
    opts = {a.ply: a.option for a in picks if a.option is not None}
    return [_Candidate(list_schedule(data, prio, opts), prio, None, None, f"seed {seed.approach} replayed")]


def _balanced_candidates(
    data: ModelData, rules: dict[str, dict[str, float]], balanced: dict[str, int]
) -> list[_Candidate]:
    return [
        _Candidate(
            list_schedule(data, rules[name], balanced, w),
            rules[name],
            w,
            balanced,
            f"list schedule ({name}, {'serial' if w is None else 'dispatch'}, balanced options)",
        )
        for name in ("longest tail", "teams last")
        for w in (None, 0)
    ]


def _cover_candidates(
    data: ModelData, rules: dict[str, dict[str, float]], cover: TripCover
) -> list[_Candidate]:
    planned = {f: s for f, s in cover.trips} | {s: f for f, s in cover.trips}
    return [
        _Candidate(
            list_schedule(data, rules[name], cover.options, w, True, planned),
            rules[name],
            w,
            cover.options,
            f"list schedule ({name}, {mode}, trip cover's options and pairs)",
            True,
            planned,
        )
        for name in ("longest tail", "teams last", "plybook order")
        for mode, w in _MODES
    ]


def _length(c: _Candidate) -> int:
    return makespan(c.timing)


def _perturb(
    data: ModelData,
    timing: Timings,
    prio: dict[str, float],
    budget_s: float,
    options: dict[str, int] | None = None,
    window: int | None = None,
    good_enough: int = 0,
    max_tries: int = 1500,
    trips: bool = False,
    planned: dict[str, str] | None = None,
) -> tuple[Timings, int]:
    """Iterated greedy: swap priorities or switch one ply's option at random; keep what is not worse.

    Options start from the incumbent's own choices. A fixed random seed and a try cap (the time budget
    or reaching ``good_enough`` only cut it short) keep it reproducible on an idle machine.
    """
    rng = random.Random(0)
    plies = list(data.instance.plies)
    flexible = [p for p in plies if len(data.jobs[p]) > 1]
    if len(plies) < 2:
        return timing, 0
    best, best_prio = timing, dict(prio)
    best_opts = {p: t.job.option for p, t in timing.items()} if options is None else dict(options)
    stop = time.perf_counter() + budget_s
    tries = 0
    while tries < max_tries and time.perf_counter() < stop and makespan(best) > good_enough:
        tries += 1
        cand, opts = dict(best_prio), dict(best_opts)
        if flexible and rng.random() < 0.3:
            ply = rng.choice(flexible)
            opts[ply] = rng.choice([j.option for j in data.jobs[ply] if j.option != opts.get(ply)])
        for _ in range(rng.choice((0, 1, 1, 2, 3))):
            a, b = rng.sample(plies, 2)
            cand[a], cand[b] = cand.get(b, 0.0), cand.get(a, 0.0)
        t = list_schedule(data, cand, opts, window, trips, planned)
        if makespan(t) <= makespan(best):
            best, best_prio, best_opts = t, cand, {p: x.job.option for p, x in t.items()}
    return best, tries
