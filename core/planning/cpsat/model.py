"""The CP-SAT interval model of the optimal approach (docs/optimal.md, "The model").

Per ply one gripper option is chosen; with it come the ply's jobs, one per robot of the option, each
running from the pick (on the table) through an optional wait holding the ply, the place (transport +
drop) to the end of that robot's return:

* the table holds one pick at a time (NoOverlap of the picks);
* a robot does one job at a time (NoOverlap of its jobs); a team option occupies both robots;
* ``place_start(after) >= place_end(before)`` for every dependency pair;
* spatial rules of :mod:`core.checks.conflicts` (region pairs' places never overlap; carriages never cross);
* under the workspace rule's phase pairs a robot may wait at the tool after the place (its drape
  lasts until its return starts), as the rule and the checks allow: one return start per ply and robot;
* two plies per trip (core.analysis.trips): per candidate pair and order one Boolean; when it holds, both
picks
  come before both places, the second place starts at the end of the first and lasts the drop-to-drop
  place, the robot's one *trip* interval (first pick to the second's return) replaces the two jobs, and
  the first ply has no return of its own;
* minimise the makespan (the last return).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ortools.sat.python import cp_model

from ...checks.phases import Phase, PhaseKey
from .jobs import ModelData, Timings, makespan


@dataclass
class Vars:
    """The model's variables a hint or a solution reads (filled while building)."""

    pick_start: dict = field(default_factory=dict)
    place_start: dict = field(default_factory=dict)
    use: dict = field(default_factory=dict)  # (ply, option) -> BoolVar
    makespan: Any = None
    ends: list = field(default_factory=list)  # per ply: end of its last return
    derived: dict = field(default_factory=dict)  # ply -> (pick end, place end, pick size, place size)
    job_size: dict = field(default_factory=dict)  # (ply, option, robot) -> size var of the job interval
    solo: dict = field(default_factory=dict)  # (ply, option) -> BoolVar: chosen and not in a trip
    trip: dict = field(default_factory=dict)  # (pair index, a first?) -> (BoolVar, start var, size var)
    first: dict = field(default_factory=dict)  # ply -> BoolVar: placed first in a trip (no own return)
    hold_size: dict = field(default_factory=dict)  # phase key -> size var of a hold interval
    #: (ply, robot) -> its return start (only where robots may wait at the tool, :func:`waits`)
    return_start: dict = field(default_factory=dict)
    #: phase key -> size var of a drape (or axis motion: (ply, option, robot)) that includes the wait
    wait_size: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Built:
    """A built model, reusable by a later search phase (hints and objective are reset per phase)."""

    model: Any  # cp_model.CpModel
    vars: Vars
    horizon: int


def _chosen(lits: list, jobs: tuple, attr: str):
    """The chosen option's duration ``attr`` as a linear expression (a constant for a single option)."""
    if len(jobs) == 1:
        return getattr(jobs[0], attr)
    return sum(lit * getattr(j, attr) for lit, j in zip(lits, jobs, strict=True))


def waits(data: ModelData) -> bool:
    """Whether a robot may wait at the tool before its return: where phase pairs keep the robots apart
    (the workspace rule, pairs the motion check learnt), letting the other robot pass first can be
    shorter than delaying the place, and the rule and the checks accept it (the drape phase lasts until
    the return starts). Not with two-ply trips (the workspace phases do not model them)."""
    return bool(data.phase_groups) and not data.trips


def build(data: ModelData, horizon: int, lower: int) -> Built:
    """The model over ``[0, horizon]`` ticks with ``makespan >= lower`` (a proven bound, in ticks)."""
    b = _Builder(data, horizon, cp_model.CpModel(), Vars())
    b.trip_literals()  # first: a ply's place length and its jobs' presence depend on them
    for ply in data.instance.plies:
        b.ply(ply)
    b.trip_intervals()
    b.resources()
    b.order_and_space()
    b.objective(lower)
    return Built(b.m, b.v, horizon)


@dataclass
class _Builder:
    """One model being built, concern by concern (the order of the calls is the order of the model's
    variables and constraints, which CP-SAT's search follows)."""

    data: ModelData
    horizon: int
    m: Any  # cp_model.CpModel
    v: Vars
    jobs_of_robot: dict[str, list] = field(default_factory=dict)
    all_jobs: list = field(default_factory=list)
    picks: list = field(default_factory=list)
    places: dict = field(default_factory=dict)
    #: ply -> [(literal, its option, place ticks)] of the trips it is carried second in / first in
    second_of: dict[str, list] = field(default_factory=dict)
    first_of: dict[str, list] = field(default_factory=dict)
    in_trip: dict[tuple[str, int], list] = field(default_factory=dict)

    def __post_init__(self) -> None:
        inst = self.data.instance
        self.jobs_of_robot = {r: [] for r in inst.robots}
        self.second_of = {p: [] for p in inst.plies}
        self.first_of = {p: [] for p in inst.plies}

    def _ordered(self, k: int, a_first: bool) -> tuple[tuple[str, int], tuple[str, int]]:
        t = self.data.trips[k]
        return ((t.a, t.option_a), (t.b, t.option_b))[:: 1 if a_first else -1]

    def trip_literals(self) -> None:
        """Per candidate pair and order one Boolean: the pair shares a trip, in that order."""
        for k, t in enumerate(self.data.trips):
            for a_first in (True, False):
                lit = self.m.new_bool_var(f"trip_{k}_{int(a_first)}")
                self.v.trip[k, a_first] = (lit, None, None)
                (fst, _ofs), (snd, osd) = self._ordered(k, a_first)
                self.second_of[snd].append((lit, osd, t.second_ab if a_first else t.second_ba))
                self.first_of[fst].append(lit)
                self.in_trip.setdefault((t.a, t.option_a), []).append(lit)
                self.in_trip.setdefault((t.b, t.option_b), []).append(lit)

    def ply(self, ply: str) -> None:
        """A ply's option choice, pick and place intervals, and its robots' optional jobs."""
        m, v, horizon = self.m, self.v, self.horizon
        jobs = self.data.jobs[ply]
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

        pick_size = m.new_int_var(min(j.pick for j in jobs), max(j.pick for j in jobs), f"pickd_{ply}")
        seconds = self.second_of[ply]
        lo = min([j.place for j in jobs] + [d for _, _, d in seconds])
        hi = max([j.place for j in jobs] + [d for _, _, d in seconds])
        place_size = m.new_int_var(lo, hi, f"placed_{ply}")
        m.add(pick_size == _chosen(lits, jobs, "pick"))
        place_of = {j.option: j.place for j in jobs}
        m.add(
            place_size == _chosen(lits, jobs, "place") + sum(lit * (d - place_of[o]) for lit, o, d in seconds)
        )
        if len(seconds) + len(self.first_of[ply]) > 1:  # a ply is in one trip at most
            m.add_at_most_one([lit for lit, _, _ in seconds] + self.first_of[ply])
        first = m.new_bool_var(f"first_{ply}")
        m.add(first == sum(self.first_of[ply]))
        v.first[ply] = first
        tail_d = _chosen(lits, jobs, "tail")
        pe = m.new_int_var(0, horizon, f"pick_end_{ply}")
        le = m.new_int_var(0, horizon, f"place_end_{ply}")
        self.picks.append(m.new_interval_var(ps, pick_size, pe, f"pickiv_{ply}"))
        self.places[ply] = m.new_interval_var(ls, place_size, le, f"placeiv_{ply}")
        m.add(ls >= pe)
        v.derived[ply] = (pe, le, pick_size, place_size)
        dwell = waits(self.data)
        if dwell:  # each robot's return starts at the place's end or later; the ply ends at the last
            robots = sorted({r for j in jobs for r in j.robots}, key=self.data.instance.robots.index)
            for r in robots:
                rs = m.new_int_var(0, horizon, f"rs_{ply}_{r}")
                m.add(rs >= le)
                v.return_start[ply, r] = rs
            end = m.new_int_var(0, horizon, f"end_{ply}")
            m.add(end >= le)
            for lit, job in zip(lits, jobs, strict=True):
                for r, ret in zip(job.robots, job.returns, strict=True):
                    m.add(end >= v.return_start[ply, r] + ret).only_enforce_if(lit)
            v.ends.append(end)
        else:
            v.ends.append(le + tail_d)
        for lit, job in zip(lits, jobs, strict=True):
            trips = self.in_trip.get((ply, job.option), [])
            if trips:  # the job of a ply carried with another is the pair's trip interval instead
                solo = m.new_bool_var(f"solo_{ply}_{job.option}")
                m.add(solo + sum(trips) == lit)
            else:
                solo = lit
            v.solo[ply, job.option] = solo
            for r, ret in zip(job.robots, job.returns, strict=True):
                size = m.new_int_var(
                    min(job.pick + job.place + ret, horizon), horizon, f"jobd_{ply}_{job.option}_{r}"
                )
                v.job_size[ply, job.option, r] = size
                back = v.return_start[ply, r] if dwell else le
                iv = m.new_optional_interval_var(ps, size, back + ret, solo, f"job_{ply}_{job.option}_{r}")
                self.jobs_of_robot[r].append(iv)
                self.all_jobs.append(iv)
        if not dwell:
            m.add(le + tail_d <= horizon).only_enforce_if(first.Not())

    def trip_intervals(self) -> None:
        """A trip holds both picks before both places, the second place from the end of the first, and
        occupies its robot as one interval from the first pick to the second's return."""
        m, v, horizon = self.m, self.v, self.horizon
        for k, t in enumerate(self.data.trips):
            for a_first in (True, False):
                lit = v.trip[k, a_first][0]
                (fst, ofs), (snd, osd) = self._ordered(k, a_first)
                m.add_implication(lit, v.use[fst, ofs])
                m.add_implication(lit, v.use[snd, osd])
                le_f = v.derived[fst][1]
                pe_s, le_s = v.derived[snd][0], v.derived[snd][1]
                m.add(v.place_start[fst] >= pe_s).only_enforce_if(lit)
                m.add(v.place_start[snd] >= le_f).only_enforce_if(lit)
                ret = next(j for j in self.data.jobs[snd] if j.option == osd).returns[0]
                start = m.new_int_var(0, horizon, f"trips_{k}_{int(a_first)}")
                size = m.new_int_var(0, horizon, f"tripd_{k}_{int(a_first)}")
                m.add(start <= v.pick_start[fst]).only_enforce_if(lit)
                m.add(start <= v.pick_start[snd]).only_enforce_if(lit)
                iv = m.new_optional_interval_var(start, size, le_s + ret, lit, f"trip_{k}_{int(a_first)}")
                v.trip[k, a_first] = (lit, start, size)
                self.jobs_of_robot[t.robot].append(iv)
                self.all_jobs.append(iv)

    def resources(self) -> None:
        """The table holds one pick at a time; a robot does one job at a time."""
        m = self.m
        m.add_no_overlap(self.picks)
        for r in self.data.instance.robots:
            m.add_no_overlap(self.jobs_of_robot[r])
        # redundant: the robots as one pool of capacity |robots| (energy reasoning across robots)
        if len(self.data.instance.robots) > 1:
            m.add_cumulative(self.all_jobs, [1] * len(self.all_jobs), len(self.data.instance.robots))

    def order_and_space(self) -> None:
        """Dependencies, region pairs and cliques, axis crossings and the phase pairs kept apart."""
        m, v, data = self.m, self.v, self.data
        for before, after in data.instance.precedence:
            m.add(v.place_start[after] >= self.places[before].end_expr())
        for a, b in data.region_pairs:
            m.add_no_overlap([self.places[a], self.places[b]])
        for clique in data.place_cliques:
            m.add_no_overlap([self.places[p] for p in clique])
        motion: dict[tuple[str, int, str], Any] = {}
        for ka, kb in data.axis_pairs:
            m.add_no_overlap([self._motion_iv(motion, *ka), self._motion_iv(motion, *kb)])
        phase_ivs: dict[PhaseKey, Any] = {}
        for group in data.phase_groups:
            m.add_no_overlap([self._phase_iv(phase_ivs, k) for k in group])

    def _motion_iv(self, motion: dict, ply: str, option: int, robot: str):
        """A robot's carriage motion of one option: from its place start to the end of its return (the
        carriage stands at the drop while the robot waits there: inside its axis span too)."""
        key = (ply, option, robot)
        if key not in motion:
            v = self.v
            job = next(j for j in self.data.jobs[ply] if j.option == option)
            ret = job.returns[job.robots.index(robot)]
            if (ply, robot) in v.return_start:
                size = self.m.new_int_var(job.place + ret, self.horizon, f"moved_{ply}_{option}_{robot}")
                v.wait_size[key] = size
                motion[key] = self.m.new_optional_interval_var(
                    v.place_start[ply],
                    size,
                    v.return_start[ply, robot] + ret,
                    v.use[ply, option],
                    f"move_{ply}_{option}_{robot}",
                )
                return motion[key]
            motion[key] = self.m.new_optional_interval_var(
                v.place_start[ply],
                job.place + ret,
                v.place_start[ply] + job.place + ret,
                v.use[ply, option],
                f"move_{ply}_{option}_{robot}",
            )
        return motion[key]

    def _phase_iv(self, phase_ivs: dict, key: PhaseKey):
        """The optional interval of one phase (present iff the option is chosen), see Job.phase."""
        if key not in phase_ivs:
            m, v = self.m, self.v
            ply, option, robot, phase, k = key
            job = next(j for j in self.data.jobs[ply] if j.option == option)
            lit, ps, ls = v.use[ply, option], v.pick_start[ply], v.place_start[ply]
            name = f"{phase}_{ply}_{option}_{robot}"
            rs = v.return_start.get((ply, robot))
            if phase is Phase.HOLD:
                size = m.new_int_var(job.pick, self.horizon, f"size_{name}")
                v.hold_size[key] = size
                phase_ivs[key] = m.new_optional_interval_var(ps, size, ls, lit, name)
            elif rs is not None and phase is Phase.DRAPE:  # until the return starts: waiting included
                size = m.new_int_var(job.place - job.transport, self.horizon, f"size_{name}")
                v.wait_size[key] = size
                phase_ivs[key] = m.new_optional_interval_var(ls + job.transport, size, rs, lit, name)
            elif rs is not None and phase is Phase.RETURN:
                a, b = job.phase(phase, k, robot, 0, -job.place)  # offsets from the return start
                phase_ivs[key] = m.new_optional_fixed_size_interval_var(rs + a, b - a, lit, name)
            else:
                a, b = job.phase(phase, k, robot, 0, 0)
                phase_ivs[key] = m.new_optional_fixed_size_interval_var(ls + a, b - a, lit, name)
        return phase_ivs[key]

    def objective(self, lower: int) -> None:
        """The makespan (the last return; a trip's first ply has none) and each robot's load under it."""
        m, v, data, inst = self.m, self.v, self.data, self.data.instance
        v.makespan = m.new_int_var(max(0, lower), self.horizon, "makespan")
        if data.trips:  # the first ply of a trip has no return of its own: its end does not count
            for ply, end in zip(inst.plies, v.ends, strict=True):
                m.add(v.makespan >= end).only_enforce_if(v.first[ply].Not())
        else:
            m.add_max_equality(v.makespan, v.ends)
        # redundant: each robot's own work fits before the makespan (the load relaxation, per
        # assignment); a trip saves the first ply's return and the second's place from the table, adds
        # the drop-to-drop place
        for r in inst.robots:
            load = [
                v.use[p, j.option] * (j.pick + j.place + j.returns[j.robots.index(r)])
                for p in inst.plies
                for j in data.jobs[p]
                if r in j.robots
            ]
            for k, t in enumerate(data.trips):
                if t.robot != r:
                    continue
                ja = next(j for j in data.jobs[t.a] if j.option == t.option_a)
                jb = next(j for j in data.jobs[t.b] if j.option == t.option_b)
                load.append(v.trip[k, True][0] * (t.second_ab - ja.returns[0] - jb.place))
                load.append(v.trip[k, False][0] * (t.second_ba - jb.returns[0] - ja.place))
            if load:
                m.add(v.makespan >= sum(load))


def hint(built: Built, data: ModelData, timing: Timings) -> None:
    """A complete hint (every variable), so CP-SAT takes it as its first solution without repair."""
    m, v = built.model, built.vars
    m.clear_hints()
    for ply, t in timing.items():
        m.add_hint(v.pick_start[ply], t.pick_start)
        m.add_hint(v.place_start[ply], t.place_start)
        pe, le, pick_size, place_size = v.derived[ply]
        in_trip = t.after is not None or not t.returns
        for var, value in (
            (pe, t.pick_start + t.job.pick),
            (le, t.place_end),
            (pick_size, t.job.pick),
            (place_size, t.place_end - t.place_start),
        ):
            m.add_hint(var, value)
        m.add_hint(v.first[ply], int(not t.returns))
        for job in data.jobs[ply]:
            lit = v.use[ply, job.option]
            if len(data.jobs[ply]) > 1:
                m.add_hint(lit, int(job.option == t.job.option))
            if v.solo[ply, job.option] is not lit:
                m.add_hint(v.solo[ply, job.option], int(job.option == t.job.option and not in_trip))
            for r, ret in zip(job.robots, job.returns, strict=True):
                mine = job.option == t.job.option and not in_trip
                size = t.release(r) - t.pick_start if mine else job.pick + job.place + ret
                m.add_hint(v.job_size[ply, job.option, r], size)
    for (k, a_first), (lit, start, size) in v.trip.items():
        tp = data.trips[k]
        fst, snd = (tp.a, tp.b) if a_first else (tp.b, tp.a)
        ofs, osd = (tp.option_a, tp.option_b) if a_first else (tp.option_b, tp.option_a)
        tf, ts = timing[fst], timing[snd]
        on = ts.after == fst and tf.job.option == ofs and ts.job.option == osd
        m.add_hint(lit, int(on))
        s0 = min(tf.pick_start, ts.pick_start)
        m.add_hint(start, s0)
        m.add_hint(size, max(0, ts.place_end + ts.job.returns[0] - s0))
    for (ply, option, *_), size in v.hold_size.items():
        t = timing[ply]
        m.add_hint(
            size,
            t.place_start - t.pick_start
            if t.job.option == option
            else next(j.pick for j in data.jobs[ply] if j.option == option),
        )
    back = {}  # (ply, robot) -> its return start in the hint
    for (ply, r), rs in v.return_start.items():
        t = timing[ply]
        back[ply, r] = t.place_end + (t.wait_of(r) if r in t.job.robots else 0)
        m.add_hint(rs, back[ply, r])
    if v.return_start:
        for ply, end in zip(data.instance.plies, v.ends, strict=True):
            m.add_hint(end, timing[ply].end)
    for key, size in v.wait_size.items():
        ply, option, robot = key[:3]
        job = next(j for j in data.jobs[ply] if j.option == option)
        ls = timing[ply].place_start
        if len(key) == 3:  # an axis motion: place start to the end of the return
            want, least = back[ply, robot] + job.returns[job.robots.index(robot)] - ls, job.place
        else:  # a drape: the end of the transport to the return start
            want, least = back[ply, robot] - ls - job.transport, job.place - job.transport
        m.add_hint(size, max(least, want))
    m.add_hint(v.makespan, makespan(timing))
