"""Warm start of the CP-SAT search: list schedules under several priority rules and an iterated greedy.

The best one gives the model its horizon and its complete hint, and it is the answer when CP-SAT has
nothing better within the time limit: valid by construction (every rule of the model is respected).
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass

from ...model.kinds import ActionKind
from ...model.schedule import Schedule
from ..bounds import TripCover, balanced_assignment, tails
from .decoder import Decoder, decoder, list_schedule
from .jobs import TICKS_PER_S, ModelData, Timings, makespan


@dataclass(frozen=True)
class _Candidate:
    timing: Timings
    priority: dict[str, float]
    window: int | None
    options: dict[str, int] | None  # options the rule fixed (None: free)
    label: str
    trips: bool = False  # greedy two-ply trips
    planned: dict[str, str] | None = None  # the trip cover's pairs, tried first


#: tries of the iterated greedy per second of the time limit (1500 at the default 60 s: about 7 s of CPU
#: on the sample, 5 ms per decode), and at most this share of the limit in CPU time (large books)
TRIES_PER_S = 25
MAX_TRIES = 5000
CPU_SHARE = 0.25


def greedy_budget(time_limit_s: float) -> tuple[int, float]:
    """(tries, CPU seconds) of the iterated greedy for a search of ``time_limit_s``: a try count, so the
    warm start is the same on a busy machine as on an idle one, unless the CPU cap cuts it short."""
    return min(MAX_TRIES, round(TRIES_PER_S * max(0.0, time_limit_s))), CPU_SHARE * max(0.0, time_limit_s)


def best_list_schedule(
    data: ModelData,
    seed: Schedule | None = None,
    tries: int = 0,
    balanced: dict[str, int] | None = None,
    good_enough: int = 0,
    cover: TripCover | None = None,
    cpu_s: float = float("inf"),
    wall_s: float = float("inf"),
) -> tuple[Timings, str]:
    """The best of a few priority rules (and of replaying the seed's pick order and options, and of the
        trip cover's options and pairs), then improved by the iterated greedy for ``tries`` decodes (split
        between the families), at most ``cpu_s`` of CPU time and ``wall_s`` of wall time (a machine so loaded
    that the CPU budget would outlast the time limit), or until the makespan is ``good_enough``."""
    inst = data.instance
    rules = _rules(data)
    dec = decoder(data)
    candidates = _rule_candidates(dec, rules)
    if seed is not None:
        candidates += _seed_candidates(dec, seed)
    if balanced is None:
        _, balanced = balanced_assignment(inst)
    if balanced:
        candidates += _balanced_candidates(dec, rules, balanced)
    if cover is not None and cover.trips and data.trips:
        candidates += _cover_candidates(dec, rules, cover)
    # the best candidate of each family (with and without the trip cover's pairs) is improved, the
    # budget split between them: the two search different neighbourhoods (planned pairs or greedy ones)
    families = [[c for c in candidates if (c.planned is not None) == f] for f in (False, True)]
    starts = sorted((min(f, key=lambda c: makespan(c.timing)) for f in families if f), key=_length)
    timing, label = starts[0].timing, starts[0].label
    stop = (time.process_time() + cpu_s, time.perf_counter() + wall_s)
    for start in starts:
        if tries <= 0 or makespan(timing) <= good_enough:
            break
        better, done = _perturb(
            dec,
            start.timing,
            start.priority,
            stop,
            start.options,
            start.window,
            good_enough,
            max_tries=tries // len(starts),
            trips=start.trips,
            planned=start.planned,
        )
        if makespan(better) < makespan(timing):
            timing, label = better, f"{start.label}, improved in {done} tries of the iterated greedy"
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


def _rule_candidates(dec: Decoder, rules: dict[str, dict[str, float]]) -> list[_Candidate]:
    data = dec.data
    trip_modes = (False, True) if data.trips else (False,)
    return [
        _Candidate(
            list_schedule(data, prio, window=w, trips=tr, dec=dec),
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


def _seed_candidates(dec: Decoder, seed: Schedule) -> list[_Candidate]:
    """The seed's pick order and options replayed (none if the seed does not pick every ply)."""
    data = dec.data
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
    return [
        _Candidate(
            list_schedule(data, prio, opts, dec=dec), prio, None, None, f"seed {seed.approach} replayed"
        )
    ]


def _balanced_candidates(
    dec: Decoder, rules: dict[str, dict[str, float]], balanced: dict[str, int]
) -> list[_Candidate]:
    data = dec.data
    return [
        _Candidate(
            list_schedule(data, rules[name], balanced, w, dec=dec),
            rules[name],
            w,
            balanced,
            f"list schedule ({name}, {'serial' if w is None else 'dispatch'}, balanced options)",
        )
        for name in ("longest tail", "teams last")
        for w in (None, 0)
    ]


def _cover_candidates(dec: Decoder, rules: dict[str, dict[str, float]], cover: TripCover) -> list[_Candidate]:
    data = dec.data
    planned = {f: s for f, s in cover.trips} | {s: f for f, s in cover.trips}
    return [
        _Candidate(
            list_schedule(data, rules[name], cover.options, w, True, planned, dec=dec),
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
    dec: Decoder,
    timing: Timings,
    prio: dict[str, float],
    stop: tuple[float, float],
    options: dict[str, int] | None = None,
    window: int | None = None,
    good_enough: int = 0,
    max_tries: int = 1500,
    trips: bool = False,
    planned: dict[str, str] | None = None,
) -> tuple[Timings, int]:
    """Iterated greedy: swap priorities or switch one ply's option at random; keep what is not worse.

    Options start from the incumbent's own choices. A fixed random seed and a try cap keep it
    reproducible; ``stop`` (CPU time, ``time.process_time``, and wall time) or reaching ``good_enough``
    cut it short.
    """
    data = dec.data
    rng = random.Random(0)
    plies = list(data.instance.plies)
    flexible = [p for p in plies if len(data.jobs[p]) > 1]
    if len(plies) < 2:
        return timing, 0
    best, best_prio = timing, dict(prio)
    best_opts = {p: t.job.option for p, t in timing.items()} if options is None else dict(options)
    tries = 0
    while (
        tries < max_tries
        and time.process_time() < stop[0]
        and time.perf_counter() < stop[1]
        and makespan(best) > good_enough
    ):
        tries += 1
        cand, opts = dict(best_prio), dict(best_opts)
        if flexible and rng.random() < 0.3:
            ply = rng.choice(flexible)
            opts[ply] = rng.choice([j.option for j in data.jobs[ply] if j.option != opts.get(ply)])
        for _ in range(rng.choice((0, 1, 1, 2, 3))):
            a, b = rng.sample(plies, 2)
            cand[a], cand[b] = cand.get(b, 0.0), cand.get(a, 0.0)
        t = list_schedule(data, cand, opts, window, trips, planned, dec=dec)
        if makespan(t) <= makespan(best):
            best, best_prio, best_opts = t, cand, {p: x.job.option for p, x in t.items()}
    return best, tries
