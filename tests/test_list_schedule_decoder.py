"""The indexed list-schedule decoder (core.planning.cpsat.decoder) gives the same schedule as the plain
one it replaced (kept below as the reference: every phase pair of the job scanned on every pass), for
random priorities, fixed options and dispatch windows, on random workspace cells (thousands of phase
pairs, robots waiting at the tool), on two-ply-trip instances and on the sample. Only the speed
differs: on the sample 59 ms per decode before, about 5 ms after (CPU, docs/optimal.md)."""

from __future__ import annotations

import random
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path

import pytest
from plyteam.core.checks.phases import Phase, PhaseKey, segments
from plyteam.core.planning.cpsat.decoder import _best_trip, _State, decoder, list_schedule
from plyteam.core.planning.cpsat.jobs import Job, ModelData, Timing, Timings, model_data
from plyteam.core.planning.cpsat.model import waits
from test_optimal_trips import _two_robot_instance
from test_optimal_trips import instance as trips_instance
from test_workspace_bound import random_cell

# ------------------------------------------------------------------ the reference: the decoder before


def _ref_push(start: int, length: int, busy: Iterable[tuple[int, int]]) -> int:
    spans = sorted(busy)
    moved = True
    while moved:
        moved = False
        for s, e in spans:
            if start < e and s < start + length:
                start, moved = e, True
    return start


def _ref_place_time(data: ModelData, done: Timings, job: Job, ready: int) -> int:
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
        new = _ref_push(start, length, busy)
        if new == start:
            return start
        start = new


def _ref_times(data, done, job, pick, ready, index, wait):
    place = _ref_place_time(data, done, job, ready)
    waits_ = dict.fromkeys(job.robots, 0)
    keys = [(job.ply, job.option, r, ph, k) for r in job.robots for ph in Phase for k in range(segments(ph))]
    while True:
        moved = False
        for key in keys:
            for q, oq, rq, pq, kq in index.get(key, ()):
                other = done.get(q)
                if other is None or other.job.option != oq:
                    continue
                x, y = other.job.phase(pq, kq, rq, other.pick_start, other.place_start, other.wait_of(rq))
                a, b = job.phase(key[3], key[4], key[2], pick, place, waits_[key[2]])
                if a < y and x < b:
                    if key[3] is Phase.HOLD:
                        pick = y
                        place = max(place, pick + job.pick)
                    elif key[3] is Phase.RETURN and wait:
                        waits_[key[2]] += y - a
                    else:
                        place += y - a
                    moved = True
        if not moved:
            new = _ref_place_time(data, done, job, place)
            if new == place:
                w = tuple(waits_[r] for r in job.robots)
                return pick, place, w if any(w) else ()
            place = new


def _ref_list_schedule(data, priority=None, options=None, window=None, trips=False, planned=None) -> Timings:
    inst = data.instance
    priority = priority or {}
    rank = {p: i for i, p in enumerate(inst.plies)}
    free = dict.fromkeys(inst.robots, 0)
    table = 0
    done: Timings = {}
    waiting = {p: set(data.preds[p]) for p in inst.plies}
    index: dict[PhaseKey, list[PhaseKey]] = defaultdict(list)
    for ka, kb in data.phase_pairs:
        index[ka].append(kb)
        index[kb].append(ka)
    may_wait = (False, True) if waits(data) and not data.axis_pairs else (False,)

    def allowed(ply):
        jobs = data.jobs[ply]
        if options and ply in options and any(j.option == options[ply] for j in jobs):
            return [j for j in jobs if j.option == options[ply]]
        return list(jobs)

    def key(p):
        return priority.get(p, 0.0), -rank[p]

    while len(done) < len(inst.plies):
        eligible = [p for p in inst.plies if p not in done and not waiting[p]]
        if planned:
            eligible = [
                p for p in eligible if p not in planned or planned[p] in done or not waiting[planned[p]] - {p}
            ] or eligible
        if window is None:
            ply = max(eligible, key=key)
        else:
            start = {p: min(max(table, *(free[r] for r in j.robots)) for j in allowed(p)) for p in eligible}
            first = min(start.values())
            ply = max((p for p in eligible if start[p] <= first + window), key=key)
        best = None
        for job in allowed(ply):
            pick = max(table, *(free[r] for r in job.robots))
            ready = max([pick + job.pick] + [done[b].place_end for b in data.preds[ply]])
            for wait in may_wait:
                p, ls, w = _ref_times(data, done, job, pick, ready, index, wait)
                t = Timing(job, p, ls, wait=w)
                if best is None or (t.end, t.place_end) < (best.end, best.place_end):
                    best = t
        pair = None
        # the two-ply trips (no phase pairs then) are the same code before and after: shared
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


# ------------------------------------------------------------------ the comparison


def _cases(data: ModelData, n: int, seed: int):
    """Random priorities (every fifth with ties), half with some options fixed, all three windows."""
    rng = random.Random(seed)
    plies = list(data.instance.plies)
    for i in range(n):
        prio = {p: rng.random() for p in plies}
        if i % 5 == 0:
            prio = {p: float(rng.randint(0, 3)) for p in plies}
        opts = None
        if i % 2:
            opts = {p: rng.choice(data.jobs[p]).option for p in plies if rng.random() < 0.7}
        yield prio, opts, (None, 0, 500)[i % 3]


def _same(data: ModelData, n: int, seed: int, trips: bool = False, planned=None) -> None:
    dec = decoder(data)
    for prio, opts, window in _cases(data, n, seed):
        got = list_schedule(data, prio, opts, window, trips, planned, dec=dec)
        want = _ref_list_schedule(data, prio, opts, window, trips, planned)
        assert got == want, (prio, opts, window)


def _same_times(data: ModelData, timing: Timings, seed: int = 0) -> int:
    """Replay ``timing`` ply by ply; before each placement every job of every unplaced ply gets the
    same earliest times (each way of waiting) from both, from random picks and place-ready times.
    Returns how many of them wait at the tool."""
    rng = random.Random(seed)
    dec = decoder(data)
    state, done = _State(dec), {}
    index: dict[PhaseKey, list[PhaseKey]] = defaultdict(list)
    for ka, kb in data.phase_pairs:
        index[ka].append(kb)
        index[kb].append(ka)
    horizon = max(t.end for t in timing.values())
    waited = 0
    for t in sorted(timing.values(), key=lambda t: t.pick_start):
        for ply in data.instance.plies:
            if ply in done:
                continue
            for job in data.jobs[ply]:
                for _ in range(3):
                    pick = rng.randrange(horizon)
                    ready = pick + job.pick + rng.choice((0, rng.randrange(500)))
                    got = state.times(job, pick, ready)
                    want = [_ref_times(data, done, job, pick, ready, index, w) for w in dec.may_wait]
                    assert got == want, (ply, job.option, pick, ready)
                    waited += sum(1 for _, _, w in got if w)
        state.place(t)
        done[t.job.ply] = t
    return waited


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_decoder_equals_the_plain_list_schedule_on_random_workspace_cells(seed):
    data = model_data(random_cell(seed, 10))
    assert len(data.phase_pairs) > 1000 and waits(data)
    _same(data, 60, seed)
    # the order-dependent pushes of a robot waiting at the tool are exercised
    assert _same_times(data, list_schedule(data)) > 0


def test_the_decoder_equals_the_plain_list_schedule_with_two_ply_trips():
    data = model_data(trips_instance())
    assert data.trips
    _same(data, 30, 0, trips=True)
    t = data.trips[0]
    _same(data, 30, 1, trips=True, planned={t.a: t.b, t.b: t.a})
    rng = random.Random(5)
    for _ in range(3):
        data = model_data(_two_robot_instance(rng))
        _same(data, 20, 2, trips=bool(data.trips))


@pytest.mark.slow
def test_the_decoder_equals_the_plain_list_schedule_on_the_sample():
    from dataclasses import replace

    from plyteam.core.planning.run import load_instance

    inst, _, _ = load_instance(Path(__file__).resolve().parents[1] / "samples/semicylinder/plybook.json")
    data = model_data(replace(inst, workspace_model=True))
    assert len(data.phase_pairs) > 5000
    _same(data, 60, 7)
    assert _same_times(data, list_schedule(data)) > 0
