"""Approach ``optimal``: a continuous-time interval model solved by OR-Tools CP-SAT, with a proven gap.

Unlike the ENHSP step models, every robot starts its next action the moment it is free. Per ply one
gripper option is chosen; with it come the ply's jobs, one per robot of the option, each running from
the pick (on the table) through an optional wait holding the ply, the place (transport + drop) to the
end of that robot's return. The rules (see docs/optimal.md):

* the table holds one pick at a time (NoOverlap of the picks);
* a robot does one job at a time (NoOverlap of its jobs); a team option occupies both robots;
* ``place_start(after) >= place_end(before)`` for every dependency pair;
* spatial rules of :mod:`core.conflicts` (region pairs' places never overlap; carriages never cross);
* minimise the makespan (the last return).

Time is integer ticks of 10 ms with every duration rounded *up*, so each model solution is a valid real
schedule (real actions fit inside their slots). The solver's objective bound is a bound of that rounded
model; at most three rounded actions per ply lie on any critical path, so the real optimum is at least
``bound`` minus their total rounding (:func:`rounding_slack_s`): the certified bound, reported next to
the relaxations of :mod:`core.planning.bounds`.

Search: list schedules (serial and dispatch, several priority rules, the seed replayed) improved by an
iterated greedy give the horizon and the warm start (``AddHint``); then LNS on a lexicographic objective
and a complete search that proves the bound. The best list schedule is returned, labelled, when CP-SAT
has nothing better within the time limit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from ..conflicts import axis_blocked_options, axis_conflicts, region_conflicts, spatial_violations
from ..errors import PlanningError
from ..instance import Instance, Option
from ..schedule import Action, Schedule, check_schedule, cycle_actions
from .bounds import balanced_assignment, compute_bounds, gap, tails, topological_order

#: experiments only: also cap each phase at this many deterministic seconds per second of its limit
DETERMINISTIC_LIMIT: float | None = None
TICKS_PER_S = 100  # 10 ms: fine enough to lose < 0.2 % to rounding, coarse enough to search fast
NUM_WORKERS = 2


def _ticks(seconds: float) -> int:
    return max(0, math.ceil(seconds * TICKS_PER_S - 1e-6))


@dataclass(frozen=True)
class Job:
    """One ply handled with one option, in integer ticks (rounded-up durations)."""

    ply: str
    option: int
    robots: tuple[str, ...]
    pick: int
    place: int
    returns: tuple[int, ...]

    @property
    def tail(self) -> int:
        return max(self.returns)


@dataclass(frozen=True)
class ModelData:
    """What the model and the list schedule share: allowed jobs, dependency and spatial pairs."""

    instance: Instance
    jobs: dict[str, tuple[Job, ...]]
    preds: dict[str, tuple[str, ...]]
    region_pairs: tuple[tuple[str, str], ...]
    axis_pairs: tuple[tuple[tuple[str, int, str], tuple[str, int, str]], ...]
    spatial: bool
    dropped_options: tuple[tuple[str, int], ...] = ()
    place_cliques: tuple[tuple[str, ...], ...] = ()
    dominated_options: tuple[tuple[str, int], ...] = ()
    #: options that pass a standing robot but are the ply's only ones: the conservative axis model
    #: cannot rule such a crossing out, so the exact check may report it
    unavoidable_options: tuple[tuple[str, int], ...] = ()


def _job(ply: str, opt: Option) -> Job:
    return Job(ply, opt.index, opt.robots, _ticks(opt.pick_s), _ticks(opt.place_s),
               tuple(_ticks(r) for r in opt.return_s))


def _ancestors(instance: Instance, order: Sequence[str]) -> dict[str, set[str]]:
    anc: dict[str, set[str]] = {p: set() for p in instance.plies}
    for ply in order:
        for b in instance.predecessors(ply):
            anc[ply] |= {b} | anc[b]
    return anc


def model_data(instance: Instance, *, spatial: bool = True) -> ModelData:
    """Jobs per ply (options crossing a standing robot dropped where the ply has others) and pairs."""
    order = topological_order(instance)
    blocked = axis_blocked_options(instance) if spatial else set()
    jobs: dict[str, tuple[Job, ...]] = {}
    dropped = []
    dominated, unavoidable = [], []
    for ply, opts in zip(instance.plies, instance.options, strict=True):
        keep = [o for o in opts if (ply, o.index) not in blocked] or list(opts)
        dropped += [(ply, o.index) for o in opts if o not in keep]
        unavoidable += [(ply, o.index) for o in keep if (ply, o.index) in blocked]
        best = _undominated(keep, spatial and not instance.axes_may_cross)
        dominated += [(ply, o.index) for o in keep if o not in best]
        jobs[ply] = tuple(_job(ply, o) for o in best)
    preds = {p: instance.predecessors(p) for p in instance.plies}
    region_pairs: list[tuple[str, str]] = []
    axis_pairs: list[tuple[tuple[str, int, str], tuple[str, int, str]]] = []
    if spatial:
        anc = _ancestors(instance, order)
        # ordered by the dependency matrix already: their places can never overlap
        region_pairs = [(a, b) for a, b in region_conflicts(instance) if a not in anc[b] and b not in anc[a]]
        allowed = {(p, j.option) for p, js in jobs.items() for j in js}
        axis_pairs = [((c.a, c.option_a, c.robot_a), (c.b, c.option_b, c.robot_b)) for c in axis_conflicts(instance)
                      if (c.a, c.option_a) in allowed and (c.b, c.option_b) in allowed]
    cliques = _place_cliques(instance, jobs, region_pairs, _ancestors(instance, order))
    return ModelData(instance, jobs, preds, tuple(region_pairs), tuple(axis_pairs), spatial, tuple(dropped),
                     cliques, tuple(dominated), tuple(unavoidable))


def _undominated(opts: list[Option], axes_matter: bool) -> list[Option]:
    """Options no other option of the ply beats: same robots, no phase longer (e.g. the twin gripper
    of the same robot). Dropping them removes symmetric choices without losing any optimum."""
    def beats(a: Option, b: Option) -> bool:
        return (a.robots == b.robots and a.pick_s <= b.pick_s and a.place_s <= b.place_s
                and all(x <= y for x, y in zip(a.return_s, b.return_s, strict=True))
                and (not axes_matter or a.axis_mm == b.axis_mm))

    out: list[Option] = []
    for k, o in enumerate(opts):
        if not any(beats(p, o) and (not beats(o, p) or j < k) for j, p in enumerate(opts) if j != k):
            out.append(o)
    return out


MAX_CLIQUES = 60


def _place_cliques(instance: Instance, jobs: dict[str, tuple[Job, ...]], region_pairs: list[tuple[str, str]],
                   anc: dict[str, set[str]]) -> tuple[tuple[str, ...], ...]:
    """Largest groups of plies whose places pairwise can never overlap (redundant NoOverlaps).

    Two places are serialised by a region conflict, by the dependency order, or because every pair of
    their options shares a robot. Pairwise constraints already say so; one NoOverlap over a whole
    group lets CP-SAT reason about the group's total place time (a much stronger bound).
    """
    adj: dict[str, set[str]] = {p: set() for p in instance.plies}
    for a, b in region_pairs:
        adj[a].add(b)
        adj[b].add(a)
    for i, a in enumerate(instance.plies):
        for b in instance.plies[i + 1:]:
            if a in anc[b] or b in anc[a] or all(set(x.robots) & set(y.robots) for x in jobs[a] for y in jobs[b]):
                adj[a].add(b)
                adj[b].add(a)
    weight = {p: min(j.place for j in jobs[p]) for p in instance.plies}
    # greedy: from every ply, grow a clique by the heaviest compatible neighbour (fast, no enumeration)
    found: set[tuple[str, ...]] = set()
    for seed in instance.plies:
        clique, cands = [seed], set(adj[seed])
        while cands:
            nxt = max(cands, key=lambda p: (weight[p], -instance.plies.index(p)))
            clique.append(nxt)
            cands &= adj[nxt]
        if len(clique) >= 3:
            found.add(tuple(sorted(clique, key=instance.plies.index)))
    cliques = list(found)
    cliques.sort(key=lambda c: -sum(weight[p] for p in c))
    return tuple(cliques[:MAX_CLIQUES])


# ----------------------------------------------------------------------------------------------- list schedule


@dataclass
class _Timing:
    """A ply's chosen job and its integer times (pick start, place start)."""

    job: Job
    pick_start: int
    place_start: int

    @property
    def place_end(self) -> int:
        return self.place_start + self.job.place

    def release(self, robot: str) -> int:
        return self.place_end + self.job.returns[self.job.robots.index(robot)]

    @property
    def end(self) -> int:
        return self.place_end + self.job.tail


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


def _place_time(data: ModelData, done: dict[str, _Timing], job: Job, ready: int) -> int:
    """Earliest place start >= ``ready`` that respects region and axis pairs with placed plies."""
    start = ready
    while True:
        busy = []
        for a, b in data.region_pairs:
            other = b if a == job.ply else a if b == job.ply else None
            if other in done:
                busy.append((done[other].place_start, done[other].place_end))
        for (pa, oa, ra), (pb, ob, rb) in data.axis_pairs:
            for (p, o, _r), (q, oq, rq) in (((pa, oa, ra), (pb, ob, rb)), ((pb, ob, rb), (pa, oa, ra))):
                if p == job.ply and o == job.option and q in done and done[q].job.option == oq:
                    busy.append((done[q].place_start, done[q].release(rq)))
        length = job.place + (job.tail if data.axis_pairs else 0)
        new = _push(start, length, busy)
        if new == start:
            return start
        start = new


def list_schedule(data: ModelData, priority: dict[str, float] | None = None,
                  options: dict[str, int] | None = None, window: int | None = None) -> dict[str, _Timing]:
    """Greedy schedule, one ply at a time, each with its earliest-finishing allowed job.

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
    done: dict[str, _Timing] = {}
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
        if window is None:
            ply = max(eligible, key=key)
        else:
            start = {p: min(max(table, *(free[r] for r in j.robots)) for j in allowed(p)) for p in eligible}
            first = min(start.values())
            ply = max((p for p in eligible if start[p] <= first + window), key=key)
        best: _Timing | None = None
        for job in allowed(ply):
            pick = max(table, *(free[r] for r in job.robots))
            ready = max([pick + job.pick] + [done[b].place_end for b in data.preds[ply]])
            t = _Timing(job, pick, _place_time(data, done, job, ready))
            if best is None or (t.end, t.place_end) < (best.end, best.place_end):
                best = t
        assert best is not None
        done[ply] = best
        table = best.pick_start + best.job.pick
        for r in best.job.robots:
            free[r] = best.release(r)
        for p in waiting:
            waiting[p].discard(ply)
    return done


def _makespan(timing: dict[str, _Timing]) -> int:
    return max((t.end for t in timing.values()), default=0)


def best_list_schedule(data: ModelData, seed: Schedule | None = None, budget_s: float = 0.0,
                       balanced: dict[str, int] | None = None) -> tuple[dict[str, _Timing], str]:
    """The best of a few priority rules (and of replaying the seed's pick order and options), then
    improved by random priority swaps for up to ``budget_s``."""
    inst = data.instance
    tail = tails(inst)
    n = len(inst.plies)
    team = {p: float(all(len(j.robots) > 1 for j in data.jobs[p])) for p in inst.plies}
    rules: dict[str, dict[str, float]] = {
        "plybook order": {p: -i for i, p in enumerate(inst.plies)},
        "longest tail": dict(tail),
        "teams first": {p: team[p] * 1e9 + tail[p] for p in inst.plies},
        "teams last": {p: -team[p] * 1e9 + tail[p] for p in inst.plies},
    }
    candidates = [(list_schedule(data, prio, window=w), prio, w, f"list schedule ({name}, {mode})")
                  for name, prio in rules.items() for mode, w in (("serial", None), ("dispatch", 0),
                                                                  ("dispatch 5 s", 5 * TICKS_PER_S))]
    if seed is not None:
        picks = sorted((a for a in seed.actions if a.kind == "pick" and a.ply in inst.plies), key=lambda a: a.start_s)
        if len(picks) == n:
            prio = {a.ply: float(n - i) for i, a in enumerate(picks)}
            opts = {a.ply: a.option for a in picks if a.option is not None}
            candidates.append((list_schedule(data, prio, opts), prio, None, f"seed {seed.approach} replayed"))
    if balanced is None:
        _, balanced = balanced_assignment(inst)
    if balanced:
        for name in ("longest tail", "teams last"):
            for w in (None, 0):
                candidates.append((list_schedule(data, rules[name], balanced, w), rules[name], w,
                                   f"list schedule ({name}, {'serial' if w is None else 'dispatch'}, "
                                   "balanced options)"))
    timing, prio, window, label = min(candidates, key=lambda c: _makespan(c[0]))
    if budget_s > 0:
        fixed = balanced if "balanced" in label else None
        better, tries = _perturb(data, timing, prio, budget_s, fixed, window)
        if _makespan(better) < _makespan(timing):
            timing, label = better, f"{label}, improved by {tries} priority swaps"
    return timing, label


def _perturb(data: ModelData, timing: dict[str, _Timing], prio: dict[str, float], budget_s: float,
             options: dict[str, int] | None = None, window: int | None = None,
             max_tries: int = 1500) -> tuple[dict[str, _Timing], int]:
    """Iterated greedy: swap priorities or switch one ply's option at random; keep what is not worse.

    Options start from the incumbent's own choices. A fixed random seed and a try cap (the time budget
    only cuts it short) keep it reproducible on an idle machine.
    """
    import random

    rng = random.Random(0)
    plies = list(data.instance.plies)
    flexible = [p for p in plies if len(data.jobs[p]) > 1]
    if len(plies) < 2:
        return timing, 0
    best, best_prio = timing, dict(prio)
    best_opts = {p: t.job.option for p, t in timing.items()} if options is None else dict(options)
    stop = time.perf_counter() + budget_s
    tries = 0
    while tries < max_tries and time.perf_counter() < stop:
        tries += 1
        cand, opts = dict(best_prio), dict(best_opts)
        if flexible and rng.random() < 0.3:
            ply = rng.choice(flexible)
            opts[ply] = rng.choice([j.option for j in data.jobs[ply] if j.option != opts.get(ply)])
        for _ in range(rng.choice((0, 1, 1, 2, 3))):
            a, b = rng.sample(plies, 2)
            cand[a], cand[b] = cand.get(b, 0.0), cand.get(a, 0.0)
        t = list_schedule(data, cand, opts, window)
        if _makespan(t) <= _makespan(best):
            best, best_prio, best_opts = t, cand, {p: x.job.option for p, x in t.items()}
    return best, tries


# ------------------------------------------------------------------------------------------------- CP-SAT model


@dataclass
class _Vars:
    pick_start: dict = field(default_factory=dict)
    place_start: dict = field(default_factory=dict)
    use: dict = field(default_factory=dict)  # (ply, option) -> BoolVar
    makespan: object = None
    ends: list = field(default_factory=list)  # per ply: end of its last return
    derived: dict = field(default_factory=dict)  # ply -> (pick end, place end, pick size, place size)
    job_size: dict = field(default_factory=dict)  # (ply, option, robot) -> size var of the job interval


def _build(data: ModelData, horizon: int, lower: int):
    from ortools.sat.python import cp_model

    inst = data.instance
    m = cp_model.CpModel()
    v = _Vars()
    jobs_of_robot: dict[str, list] = {r: [] for r in inst.robots}
    all_jobs = []
    picks, places = [], {}
    ends = []
    for ply in inst.plies:
        jobs = data.jobs[ply]
        ps = m.new_int_var(0, horizon, f"pick_{ply}")
        ls = m.new_int_var(0, horizon, f"place_{ply}")
        v.pick_start[ply], v.place_start[ply] = ps, ls
        lits = []
        for job in jobs:
            lit = m.new_constant(1) if len(jobs) == 1 else m.new_bool_var(f"use_{ply}_{job.option}")
            v.use[ply, job.option] = lit
            lits.append(lit)
        if len(jobs) > 1:
            m.add_exactly_one(lits)
        pick_d = sum(lit * j.pick for lit, j in zip(lits, jobs, strict=True)) if len(jobs) > 1 else jobs[0].pick
        place_d = sum(lit * j.place for lit, j in zip(lits, jobs, strict=True)) if len(jobs) > 1 else jobs[0].place
        tail_d = sum(lit * j.tail for lit, j in zip(lits, jobs, strict=True)) if len(jobs) > 1 else jobs[0].tail
        pick_size = m.new_int_var(min(j.pick for j in jobs), max(j.pick for j in jobs), f"pickd_{ply}")
        place_size = m.new_int_var(min(j.place for j in jobs), max(j.place for j in jobs), f"placed_{ply}")
        m.add(pick_size == pick_d)
        m.add(place_size == place_d)
        pe = m.new_int_var(0, horizon, f"pick_end_{ply}")
        le = m.new_int_var(0, horizon, f"place_end_{ply}")
        picks.append(m.new_interval_var(ps, pick_size, pe, f"pickiv_{ply}"))
        places[ply] = m.new_interval_var(ls, place_size, le, f"placeiv_{ply}")
        m.add(ls >= pe)
        v.derived[ply] = (pe, le, pick_size, place_size)
        ends.append(le + tail_d)
        for lit, job in zip(lits, jobs, strict=True):
            for r, ret in zip(job.robots, job.returns, strict=True):
                size = m.new_int_var(min(job.pick + job.place + ret, horizon), horizon, f"jobd_{ply}_{job.option}_{r}")
                v.job_size[ply, job.option, r] = size
                iv = m.new_optional_interval_var(ps, size, le + ret, lit, f"job_{ply}_{job.option}_{r}")
                jobs_of_robot[r].append(iv)
                all_jobs.append(iv)
        m.add(le + tail_d <= horizon)
    m.add_no_overlap(picks)
    for r in inst.robots:
        m.add_no_overlap(jobs_of_robot[r])
    # redundant: the robots as one pool of capacity |robots| (energy reasoning across robots)
    if len(inst.robots) > 1:
        m.add_cumulative(all_jobs, [1] * len(all_jobs), len(inst.robots))
    le_of = {p: places[p].end_expr() for p in inst.plies}
    for before, after in inst.precedence:
        m.add(v.place_start[after] >= le_of[before])
    for a, b in data.region_pairs:
        m.add_no_overlap([places[a], places[b]])
    for clique in data.place_cliques:
        m.add_no_overlap([places[p] for p in clique])
    motion: dict[tuple[str, int, str], object] = {}

    def motion_iv(ply: str, option: int, robot: str):
        key = (ply, option, robot)
        if key not in motion:
            job = next(j for j in data.jobs[ply] if j.option == option)
            ret = job.returns[job.robots.index(robot)]
            motion[key] = m.new_optional_interval_var(
                v.place_start[ply], job.place + ret, v.place_start[ply] + job.place + ret,
                v.use[ply, option], f"move_{ply}_{option}_{robot}")
        return motion[key]

    for ka, kb in data.axis_pairs:
        m.add_no_overlap([motion_iv(*ka), motion_iv(*kb)])
    v.makespan = m.new_int_var(max(0, lower), horizon, "makespan")
    m.add_max_equality(v.makespan, ends)
    # redundant: each robot's own work fits before the makespan (the load relaxation, per assignment)
    for r in inst.robots:
        load = [v.use[p, j.option] * (j.pick + j.place + j.returns[j.robots.index(r)])
                for p in inst.plies for j in data.jobs[p] if r in j.robots]
        if load:
            m.add(v.makespan >= sum(load))
    v.ends = ends
    return m, v


def _hint(m, v: _Vars, data: ModelData, timing: dict[str, _Timing]) -> None:
    """A complete hint (every variable), so CP-SAT takes it as its first solution without repair."""
    for ply, t in timing.items():
        m.add_hint(v.pick_start[ply], t.pick_start)
        m.add_hint(v.place_start[ply], t.place_start)
        pe, le, pick_size, place_size = v.derived[ply]
        for var, value in ((pe, t.pick_start + t.job.pick), (le, t.place_end), (pick_size, t.job.pick),
                           (place_size, t.job.place)):
            m.add_hint(var, value)
        for job in data.jobs[ply]:
            lit = v.use[ply, job.option]
            if len(data.jobs[ply]) > 1:
                m.add_hint(lit, int(job.option == t.job.option))
            for r, ret in zip(job.robots, job.returns, strict=True):
                size = t.place_end + ret - t.pick_start if job is t.job else job.pick + job.place + ret
                m.add_hint(v.job_size[ply, job.option, r], size)
    m.add_hint(v.makespan, _makespan(timing))


def _run(data: ModelData, hint: dict[str, _Timing], lower_s: float, time_limit_s: float,
         random_seed: int = 0, lns_only: bool = False, compact: bool = False, built=None):
    """Build (or reuse ``built``), hint and solve.

    Returns (solver, status name, timing or None, makespan bound in ticks, built model for reuse).
    """
    from ortools.sat.python import cp_model

    if built is None:
        horizon = _makespan(hint)
        built = (*_build(data, horizon, math.ceil(lower_s * TICKS_PER_S - 1e-6)), horizon)
    m, v, horizon = built
    m.clear_hints()
    _hint(m, v, data, hint)
    m.add(v.makespan <= _makespan(hint))  # the hint is a solution: only better ones are of interest
    weight = len(v.ends) * horizon + 1
    if compact:  # lexicographic: makespan first, then every ply done early (lets LNS leave plateaus)
        m.minimize(v.makespan * weight + sum(v.ends))
    else:
        m.minimize(v.makespan)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = max(0.05, time_limit_s)
    if DETERMINISTIC_LIMIT is not None:  # experiments: the same work budget whatever the machine load
        solver.parameters.max_deterministic_time = DETERMINISTIC_LIMIT * time_limit_s
    solver.parameters.num_workers = NUM_WORKERS
    solver.parameters.random_seed = random_seed
    solver.parameters.use_lns_only = lns_only
    status = solver.solve(m)
    name = solver.status_name(status)
    timing = None
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        timing = {}
        for ply in data.instance.plies:
            jobs = data.jobs[ply]
            job = jobs[0] if len(jobs) == 1 else next(j for j in jobs if solver.boolean_value(v.use[ply, j.option]))
            timing[ply] = _Timing(job, solver.value(v.pick_start[ply]), solver.value(v.place_start[ply]))
    # CP-SAT's objective bound is proven whatever the status (UNKNOWN: no better solution in time)
    bound = solver.best_objective_bound if status != cp_model.MODEL_INVALID else 0
    if compact:  # bound of makespan * W + sum(ends) with 0 <= sum(ends) < W
        bound = bound // weight
    if status == cp_model.INFEASIBLE:  # the hint itself is a solution: only a bug gets here
        raise PlanningError(f"optimal: CP-SAT calls the model of {data.instance.name} infeasible")
    return solver, name, timing, bound, built


#: below this many plies one complete search usually proves optimality; above it, a first phase of
#: large-neighbourhood search improves the warm start quickly and a complete phase closes the bound.
LNS_FROM_PLIES = 12
#: (share of the remaining time, search). "lns": large-neighbourhood search only, on a lexicographic
#: objective (makespan, then the sum of ply end times) that keeps improving on makespan plateaus;
#: "complete": the full portfolio on the makespan alone, which proves the bound (and optimality when it
#: can); "lns-balanced": LNS with the options of bounds.balanced_assignment fixed (available, not default)
PHASES: list[tuple[float, str]] = [(0.6, "lns"), (1.0, "complete")]


def _balanced_data(data: ModelData, chosen: dict[str, int]) -> ModelData | None:
    """The model restricted to the balanced assignment's options (None if that changes nothing)."""
    from dataclasses import replace

    jobs = {p: tuple(j for j in js if j.option == chosen.get(p)) or js for p, js in data.jobs.items()}
    if all(len(jobs[p]) == len(data.jobs[p]) for p in jobs):
        return None
    return replace(data, jobs=jobs)


def rounding_slack_s(data: ModelData) -> float:
    """Most the rounded-up durations can add to any critical path: per ply its pick, place and one
    return (a path never holds two returns of one ply), for the worst of its options."""
    def up(ticks: int, seconds: float) -> float:
        return max(0.0, ticks / TICKS_PER_S - seconds)

    total = 0.0
    for ply in data.instance.plies:
        worst = 0.0
        for job in data.jobs[ply]:
            o = data.instance.option(ply, job.option)
            worst = max(worst, up(job.pick, o.pick_s) + up(job.place, o.place_s)
                        + max(up(t, r) for t, r in zip(job.returns, o.return_s, strict=True)))
        total += worst
    return total


def _certified_s(bound_ticks: float, data: ModelData) -> float:
    """Real-time bound from the rounded model's proven bound."""
    return max(0.0, math.floor(bound_ticks + 1e-9) / TICKS_PER_S - rounding_slack_s(data) - 1e-9)


def relaxation_bound(instance: Instance, *, time_limit_s: float, hint_bound_s: float = 0.0) -> float:
    """CP-SAT's proven bound of the model without spatial rules: valid for every approach's schedule."""
    data = model_data(instance, spatial=False)
    timing, _ = best_list_schedule(data)
    _, _, _, bound, _ = _run(data, timing, hint_bound_s, time_limit_s)
    return _certified_s(bound, data)


# ---------------------------------------------------------------------------------------------------- schedule


def to_schedule(instance: Instance, timing: dict[str, _Timing], approach: str) -> Schedule:
    """Real-time actions: each starts at its slot, lasts its exact duration (fits in the rounded slot)."""
    actions: list[Action] = []
    for ply in instance.plies:
        t = timing[ply]
        pick, place, returns = cycle_actions(instance, ply, t.job.option, t.pick_start / TICKS_PER_S,
                                             t.place_start / TICKS_PER_S)
        actions += [pick, place, *returns]
    return Schedule(approach, tuple(actions)).sorted()


def solve(instance: Instance, *, approach: str = "optimal", engine: str = "cp-sat", time_limit_s: float = 60.0,
          seed: Schedule | None = None) -> Schedule:
    """Best schedule CP-SAT finds within ``time_limit_s`` (never worse than the list schedule), with its gap."""
    if engine != "cp-sat":
        raise PlanningError(f"approach optimal runs with engine cp-sat, not {engine!r}")
    t0 = time.perf_counter()
    if not instance.plies:
        return Schedule(approach, (), {"engine": engine, "status": "optimal", "wall_s": 0.0,
                                       "lower_bound_s": 0.0, "gap": 0.0})
    bounds = compute_bounds(instance)
    _, chosen = balanced_assignment(instance)
    data = model_data(instance, spatial=True)
    start_timing, start_label = best_list_schedule(data, seed, budget_s=min(1.0, 0.1 * time_limit_s),
                                                   balanced=chosen)
    status, timing, cp_bound_s, phases = "fallback-list-schedule", start_timing, None, []
    n = len(instance.plies)
    plan = PHASES if n >= LNS_FROM_PLIES else [(1.0, "complete")]
    balanced = _balanced_data(data, chosen)
    built = None
    for share, search in plan:
        remaining = time_limit_s - (time.perf_counter() - t0)
        if remaining <= 0.05:
            break
        if search == "lns-balanced" and balanced is None:
            continue
        model, hint, reuse = data, timing, built
        if search == "lns-balanced":  # start from the balanced options' own list schedule
            model, reuse = balanced, None
            hint, _ = best_list_schedule(balanced, budget_s=min(0.5, 0.05 * remaining), balanced=chosen)
        solver, name, found, bound_ticks, made = _run(model, hint, bounds.best_s, remaining * share,
                                                      lns_only=search != "complete",
                                                      compact=search != "complete", built=reuse)
        if model is data:
            built = made
        phases.append({"search": search, "status": name, "wall_s": round(solver.wall_time, 4),
                       "deterministic_time": round(solver.response_proto.deterministic_time, 3),
                       "branches": solver.num_branches, "conflicts": solver.num_conflicts,
                       "objective_s": None if found is None else _makespan(found) / TICKS_PER_S})
        if search == "complete":  # the only phase whose bound holds for the whole model
            cp_bound_s = max(cp_bound_s or 0.0, _certified_s(bound_ticks, data))
        if found is None:
            continue
        if _makespan(found) <= _makespan(timing):
            timing = found
            status = "feasible" if search == "lns-balanced" else \
                {"OPTIMAL": "optimal", "FEASIBLE": "feasible"}.get(name, name.lower())
        if name == "OPTIMAL" and search != "lns-balanced":
            break
    schedule = to_schedule(instance, timing, approach)
    if seed is not None and seed.makespan_s < schedule.makespan_s - 1e-6 and not check_schedule(instance, seed) \
            and not spatial_violations(instance, seed):
        schedule, status = Schedule(approach, seed.actions).sorted(), f"seed-kept ({status})"
    problems = check_schedule(instance, schedule)
    spatial = spatial_violations(instance, schedule)
    if not data.unavoidable_options:
        problems += spatial
    if problems:  # a bug, never bad input: the model and the checks disagree
        raise PlanningError(f"optimal schedule of {instance.name} failed the check: {problems[0]}")
    lower = max(bounds.best_s, cp_bound_s or 0.0)
    makespan = schedule.makespan_s
    planner = {
        "engine": engine,
        "status": status,
        "wall_s": round(time.perf_counter() - t0, 4),
        "lower_bound_s": round(lower, 6),
        "gap": None if gap(makespan, lower) is None else round(gap(makespan, lower), 6),
        "bounds": {**{k: (None if x is None else round(x, 6)) for k, x in bounds.as_dict().items()},
                   "cpsat_s": None if cp_bound_s is None else round(cp_bound_s, 6)},
        "time_limit_s": time_limit_s,
        "num_workers": NUM_WORKERS,
        "time_resolution_s": 1 / TICKS_PER_S,
        "warm_start": start_label,
        "warm_start_makespan_s": round(_makespan(start_timing) / TICKS_PER_S, 6),
        "spatial": {"region_pairs": len(data.region_pairs), "axis_pairs": len(data.axis_pairs),
                    "place_cliques": len(data.place_cliques),
                    "options_avoided": [f"{p}#{o}" for p, o in data.dropped_options],
                    "options_crossing_unavoidably": [f"{p}#{o}" for p, o in data.unavoidable_options],
                    "violations": len(spatial)},
        "options_dominated": [f"{p}#{o}" for p, o in data.dominated_options],
        "validated_by": ["plyteam-spatial-check"],  # check_schedule too; the pipeline lists that one
    }
    if phases:
        planner["solver"] = phases
    if seed is not None:
        planner["seed"] = {"approach": seed.approach, "makespan_s": round(seed.makespan_s, 6)}
    return Schedule(approach, schedule.actions, planner)
