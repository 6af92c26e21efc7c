"""The data the CP-SAT model and the list schedules share: jobs in integer ticks, spatial pairs, cliques.

Time is integer ticks of 10 ms with every duration rounded *up*, so each solution of the rounded model
is a valid real schedule (real actions fit inside their slots; :func:`to_schedule` writes the real
durations). :mod:`.certify` turns a bound of the rounded model back into a bound of the real one.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, replace

from ...analysis.partial_order import ordered
from ...analysis.trips import trip_model, trip_pairs
from ...checks.conflicts import axis_blocked_options, axis_conflicts, region_conflicts
from ...checks.phases import Phase, PhaseKey, segments
from ...checks.workspace import enforced, planned_pairs
from ...model.instance import Instance, Option, undominated
from ...model.schedule import Action, Schedule, cycle_actions
from ..bounds import trip_cover

TICKS_PER_S = 100  # 10 ms: fine enough to lose < 0.2 % to rounding, coarse enough to search fast
MAX_CLIQUES = 60
#: at most this many two-ply trip candidates in the model (closest in lay-up order first): each is two
#: Booleans and two optional intervals; beyond it the model grows faster than the search gains
MAX_TRIP_PAIRS = 600


def ticks(seconds: float) -> int:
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
    #: the transport share of the place, rounded up
    transport: int = 0

    @property
    def tail(self) -> int:
        return max(self.returns)

    def phase(
        self, phase: Phase, k: int, robot: str, pick_start: int, place_start: int, wait: int = 0
    ) -> tuple[int, int]:
        """Segment ``k`` of a phase in ticks for the given pick and place starts and the ``wait`` of
        ``robot`` at the tool before its return (the drape lasts until the return starts). The segments
        of a robot never overlap; a real pose lies in the envelope of the segment holding its time or is
        at most one 10 ms rounding away from it (core.checks.workspace.MOTION_MARGIN_MM)."""
        if phase is Phase.HOLD:
            return pick_start, place_start
        n = segments(phase)
        if phase is Phase.TRANSPORT:
            return place_start + self.transport * k // n, place_start + self.transport * (k + 1) // n
        if phase is Phase.DRAPE:
            return place_start + self.transport, place_start + self.place + wait
        end = place_start + self.place + wait
        ret = self.returns[self.robots.index(robot)]
        return end + ret * k // n, end + ret * (k + 1) // n


AxisKey = tuple[str, int, str]  # (ply, option, robot)


@dataclass(frozen=True)
class TripPair:
    """Two plies one robot may carry together (core.analysis.trips), with the second place in both orders:
    ``second_ab`` the place of ``b`` from the drop of ``a`` (ticks, rounded up), ``second_ba`` the reverse;
    ``*_s`` the real durations."""

    a: str
    option_a: int
    b: str
    option_b: int
    robot: str
    second_ab: int
    second_ba: int
    second_ab_s: float
    second_ba_s: float


@dataclass(frozen=True)
class ModelData:
    """What the model and the list schedule share: allowed jobs, dependency and spatial pairs."""

    instance: Instance
    jobs: dict[str, tuple[Job, ...]]
    preds: dict[str, tuple[str, ...]]
    region_pairs: tuple[tuple[str, str], ...]
    axis_pairs: tuple[tuple[AxisKey, AxisKey], ...]
    spatial: bool
    dropped_options: tuple[tuple[str, int], ...] = ()
    place_cliques: tuple[tuple[str, ...], ...] = ()
    dominated_options: tuple[tuple[str, int], ...] = ()
    #: options that pass a standing robot but are the ply's only ones: the conservative axis model
    #: cannot rule such a crossing out, so the exact check may report it
    unavoidable_options: tuple[tuple[str, int], ...] = ()
    #: phase pairs of different robots whose workspaces conflict (core.checks.workspace): never at the same
    #: time
    phase_pairs: tuple[tuple[PhaseKey, PhaseKey], ...] = ()
    #: the same pairs covered by groups of phases that pairwise may not overlap (one NoOverlap each)
    phase_groups: tuple[tuple[PhaseKey, ...], ...] = ()
    #: candidate two-ply trips (empty: one ply per trip)
    trips: tuple[TripPair, ...] = ()
    #: False when MAX_TRIP_PAIRS cut candidates off: the model's bound then holds for the model only
    trips_complete: bool = True


def _job(ply: str, opt: Option) -> Job:
    place = ticks(opt.place_s)
    transport = place if opt.transport_s is None else min(place, ticks(opt.transport_s))
    returns = tuple(ticks(r) for r in opt.return_s)
    return Job(ply, opt.index, opt.robots, ticks(opt.pick_s), place, returns, transport)


def model_data(instance: Instance, *, spatial: bool = True) -> ModelData:
    """Jobs per ply (options crossing a standing robot dropped where the ply has others) and pairs."""
    blocked = axis_blocked_options(instance) if spatial else set()
    workspace = spatial and enforced(instance)
    jobs: dict[str, tuple[Job, ...]] = {}
    dropped, dominated, unavoidable = [], [], []
    pairs, complete = _trip_candidates(instance)
    in_trip = {(p, o) for t in pairs for p, o in ((t[0], t[1]), (t[2], t[3]))}
    for ply, opts in zip(instance.plies, instance.options, strict=True):
        keep = [o for o in opts if (ply, o.index) not in blocked] or list(opts)
        dropped += [(ply, o.index) for o in opts if o not in keep]
        unavoidable += [(ply, o.index) for o in keep if (ply, o.index) in blocked]
        # where the workspace model applies an option's geometry matters, not only its durations; a
        # twin gripper matters where it lets the robot carry a second ply
        best = keep if workspace else undominated(keep, same_axis=spatial and not instance.axes_may_cross)
        best = [o for o in keep if o in best or (ply, o.index) in in_trip]
        dominated += [(ply, o.index) for o in keep if o not in best]
        jobs[ply] = tuple(_job(ply, o) for o in best)
    preds = {p: instance.predecessors(p) for p in instance.plies}
    anc = instance.ancestors()
    region_pairs: list[tuple[str, str]] = []
    axis_pairs: list[tuple[AxisKey, AxisKey]] = []
    if spatial:
        # pairs the dependency order already serialises can never overlap: no constraint needed
        region_pairs = [(a, b) for a, b in region_conflicts(instance) if not ordered(a, b, anc)]
        allowed = {(p, j.option) for p, js in jobs.items() for j in js}
        axis_pairs = [
            ((c.a, c.option_a, c.robot_a), (c.b, c.option_b, c.robot_b))
            for c in axis_conflicts(instance)
            if (c.a, c.option_a) in allowed and (c.b, c.option_b) in allowed
        ]
    cliques = _place_cliques(instance, jobs, region_pairs, anc)
    phase_pairs = (
        tuple(planned_pairs(instance, {(p, j.option) for p, js in jobs.items() for j in js}))
        if spatial
        else ()
    )
    trips = _trip_pairs(instance, pairs, jobs)
    return ModelData(
        instance,
        jobs,
        preds,
        tuple(region_pairs),
        tuple(axis_pairs),
        spatial,
        tuple(dropped),
        cliques,
        tuple(dominated),
        tuple(unavoidable),
        phase_pairs,
        phase_groups(phase_pairs),
        trips,
        complete,
    )


def _trip_candidates(instance: Instance) -> tuple[list[tuple[str, int, str, int]], bool]:
    """Pairs that may share a trip — the trip cover's pairs first (the bound's best partition, so the
    model can realise it), then the closest in lay-up order — at most :data:`MAX_TRIP_PAIRS`; and
    whether that is all of them."""
    pairs = trip_pairs(instance)
    if len(pairs) <= MAX_TRIP_PAIRS:
        return pairs, True
    pos = {p: i for i, p in enumerate(instance.layup_order())}
    cover = trip_cover(instance)
    planned = {frozenset(t) for t in cover.trips} if cover is not None else set()
    pairs.sort(
        key=lambda t: (
            frozenset((t[0], t[2])) not in planned,
            abs(pos[t[0]] - pos[t[2]]),
            pos[t[0]],
            t[1],
            t[3],
        )
    )
    return pairs[:MAX_TRIP_PAIRS], False


def _trip_pairs(
    instance: Instance, pairs: list[tuple[str, int, str, int]], jobs: dict[str, tuple[Job, ...]]
) -> tuple[TripPair, ...]:
    """Candidate trips in ticks; of gripper assignments with the same durations (the twin grippers of one
    robot swapped) only the first is kept: the swap changes nothing the model sees."""
    model = trip_model(instance)
    allowed = {(p, j.option) for p, js in jobs.items() for j in js}
    out, seen = [], set()
    for a, oa, b, ob in pairs:
        if (a, oa) not in allowed or (b, ob) not in allowed:
            continue
        A, B = instance.option(a, oa), instance.option(b, ob)
        ab, ba = model.second_place_s(a, A, b, B), model.second_place_s(b, B, a, A)
        key = (a, b, A.robots, A.pick_s, A.place_s, A.return_s, B.pick_s, B.place_s, B.return_s, ab, ba)
        if key in seen:
            continue
        seen.add(key)
        out.append(TripPair(a, oa, b, ob, A.robots[0], ticks(ab), ticks(ba), ab, ba))
    return tuple(out)


def phase_groups(pairs: tuple[tuple[PhaseKey, PhaseKey], ...]) -> tuple[tuple[PhaseKey, ...], ...]:
    """Cover the conflicting pairs by groups whose members pairwise never overlap in time.

    Two phases of one robot never overlap anyway (its jobs do not), so a group may hold any of them
    together; phases of different robots only if they conflict. Greedy: from each uncovered pair, grow
    the group by every phase compatible with all members. One NoOverlap over a group replaces its
    pairs and lets CP-SAT reason about the group's total time.
    """
    conflicts: dict[PhaseKey, set[PhaseKey]] = defaultdict(set)
    for a, b in pairs:
        conflicts[a].add(b)
        conflicts[b].add(a)
    robot_of: dict[str, list[PhaseKey]] = defaultdict(list)
    for k in conflicts:
        robot_of[k[2]].append(k)

    def compatible(k: PhaseKey) -> set[PhaseKey]:
        return conflicts[k] | set(robot_of[k[2]])

    covered: set[tuple[PhaseKey, PhaseKey]] = set()
    groups: list[tuple[PhaseKey, ...]] = []
    for a, b in pairs:
        if (a, b) in covered:
            continue
        group = [a, b]
        cands = (compatible(a) & compatible(b)) - {a, b}
        # prefer phases that cover most still-open pairs with the group
        while cands:
            nxt = max(cands, key=lambda k: (sum(1 for g in group if g in conflicts[k]), k))
            if not any(g in conflicts[nxt] for g in group):
                break
            group.append(nxt)
            cands &= compatible(nxt)
            cands.discard(nxt)
        for i, x in enumerate(group):
            for y in group[i + 1 :]:
                covered.add((x, y))
                covered.add((y, x))
        groups.append(tuple(group))
    return tuple(groups)


def _place_cliques(
    instance: Instance,
    jobs: dict[str, tuple[Job, ...]],
    region_pairs: list[tuple[str, str]],
    anc: dict[str, frozenset[str]],
) -> tuple[tuple[str, ...], ...]:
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
        for b in instance.plies[i + 1 :]:
            if ordered(a, b, anc) or all(set(x.robots) & set(y.robots) for x in jobs[a] for y in jobs[b]):
                adj[a].add(b)
                adj[b].add(a)
    weight = {p: min(j.place for j in jobs[p]) for p in instance.plies}
    rank = {p: i for i, p in enumerate(instance.plies)}
    # greedy: from every ply, grow a clique by the heaviest compatible neighbour (fast, no enumeration)
    found: set[tuple[str, ...]] = set()
    for seed in instance.plies:
        clique, cands = [seed], set(adj[seed])
        while cands:
            nxt = max(cands, key=lambda p: (weight[p], -rank[p]))
            clique.append(nxt)
            cands &= adj[nxt]
        if len(clique) >= 3:
            found.add(tuple(sorted(clique, key=rank.__getitem__)))
    # heaviest first, ties in plybook order: the model must not depend on the set's (hash) order
    cliques = sorted(found, key=lambda c: (-sum(weight[p] for p in c), [rank[p] for p in c]))
    return tuple(cliques[:MAX_CLIQUES])


@dataclass(frozen=True)
class Timing:
    """A ply's chosen job and its integer times (pick start, place start). In a two-ply trip the second
    ply's place comes from the first's drop (``after``, its length ``place``) and the first has no return
    of its own (``returns`` False): the robot goes on to the second drop."""

    job: Job
    pick_start: int
    place_start: int
    place: int | None = None
    after: str | None = None
    returns: bool = True
    #: real duration of the place from ``after``'s drop (seconds)
    place_s: float | None = None
    #: per robot of the job (its order): ticks it waits at the tool after the place before its return,
    #: so that the other robot can pass first (the workspace rule's drape lasts until the return starts);
    #: empty: no robot waits
    wait: tuple[int, ...] = ()

    @property
    def place_end(self) -> int:
        return self.place_start + (self.job.place if self.place is None else self.place)

    def wait_of(self, robot: str) -> int:
        return self.wait[self.job.robots.index(robot)] if self.wait else 0

    def release(self, robot: str) -> int:
        if not self.returns:
            return self.place_end
        return self.place_end + self.wait_of(robot) + self.job.returns[self.job.robots.index(robot)]

    @property
    def end(self) -> int:
        if not self.returns:
            return self.place_end
        return max(self.release(r) for r in self.job.robots)


Timings = dict[str, Timing]


def makespan(timing: Timings) -> int:
    return max((t.end for t in timing.values()), default=0)


def to_schedule(instance: Instance, timing: Timings, approach: str) -> Schedule:
    """Real-time actions: each starts at its slot, lasts its exact duration (fits in the rounded slot)."""
    actions: list[Action] = []
    for ply in instance.plies:
        t = timing[ply]
        pick, place, returns = cycle_actions(
            instance, ply, t.job.option, t.pick_start / TICKS_PER_S, t.place_start / TICKS_PER_S
        )
        if t.after is not None and t.place_s is not None:
            place = replace(place, end_s=place.start_s + t.place_s, from_ply=t.after)
            returns = [replace(r, start_s=place.end_s, end_s=place.end_s + r.duration_s) for r in returns]
        if t.wait:  # a robot that waits at the tool returns at its slot (after the real place's end)
            returns = [
                _returning_at(r, (t.place_end + t.wait_of(r.robots[0])) / TICKS_PER_S) for r in returns
            ]
        actions += [pick, place, *(returns if t.returns else [])]
    return Schedule(approach, tuple(actions)).sorted()


def _returning_at(ret: Action, start_s: float) -> Action:
    """The return moved to ``start_s`` when that is later (a robot that waited at the tool)."""
    if start_s <= ret.start_s:
        return ret
    return replace(ret, start_s=start_s, end_s=start_s + ret.duration_s)
