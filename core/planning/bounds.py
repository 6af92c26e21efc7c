"""Proven lower bounds on the makespan of any valid schedule of an :class:`~core.model.instance.Instance`.

A cycle time is only defensible next to a bound no schedule can beat: ``gap = makespan / bound - 1``
says how much better any planner could possibly do. Every bound here is a *relaxation* of the rules
:func:`core.checks.schedule_check.check_schedule` enforces (table holds one pick at a time, each robot handles
one ply at a time from pick to the end of its return, a ply is placed only after its predecessors are
down), so it holds for every approach. Spatial rules (``core.checks.conflicts``) are ignored, which keeps the
bound valid for schedules that break them too.

The cheap bounds (microseconds, always computed):

* **table** — picks never overlap and start at 0; after its pick a ply still needs at least its place,
  the places of every ply that must follow it, and the slowest return (the tail ``q``). Ordering picks
  by decreasing tail (Jackson's rule) minimises ``max(pick end + q)`` exactly, so that value is a bound.
* **precedence** — the longest chain of the dependency DAG with minimal durations (heads + tails).
* **robot load** — every ply costs at least its cheapest robot-seconds (team options count on every
  robot they use); the robots share them evenly at best, and a robot that every option of a ply needs
  carries that ply alone.
* **assignment** (two robots) — the exact minimum over all option choices of the busier robot's work
  (pick + place + return of its plies, team plies on both), by a dynamic programme over R1's load on a
  10 ms grid, coarser for huge instances (each ply's load rounded down: the bound stays below).

CP-SAT's certified bound of the model without spatial rules joins them in
:func:`core.planning.cpsat.certify.certified_bounds` (this module stays free of the solver).

**Two plies per trip** (``Instance.two_per_trip``, core.analysis.trips) breaks "one ply per trip": the second
ply's place starts at the first's drop (it may be shorter than from the table) and the first ply has
no return of its own. Every relaxation then uses, per ply and option, the least of each variant over
every partner the check would accept (all of them, not only the model's candidates): the place
``min(place_s, drop-to-drop place)``, the time after the place ``min(return, drop-to-drop place of a
partner + its return)``, and the robot work ``min(pick + place + return, half the cost of the cheapest
trip with a partner)`` — a trip's robot time ``pick_a + pick_b + first place + second place + one return``
split evenly between its two plies, so any mix of single and double trips costs each robot at least
the sum of these shares.

The half shares let every ply pair with its best partner at once. **trip cover** (:func:`trip_cover`)
removes that slack: a robot's trips never overlap (holding is part of the trip), so its busy time is
the sum over its *units* — a ply alone (``pick + place + return``) or a trip of two (``pick_a + pick_b
+ first place + drop-to-drop place + one return``) — and every ply is in exactly one unit. The least
over all such partitions (and option choices) of the busier robot's sum is a mixed-integer programme
(a set partition by singles and pairs, with the robots' loads); HiGHS (scipy) solves it or stops at
its time limit with a proven dual bound. Either figure, less a float tolerance, bounds the makespan.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..analysis.trips import TripModel, trip_model, trip_pairs
from ..model.instance import Instance, Option

#: (ply, option index) -> (least place, least time after the place, least robot work of the ply)
Relief = dict[tuple[str, int], tuple[float, float, float]]


def trip_relief(instance: Instance) -> Relief:
    """Per ply and option the least place, post-place time and robot work when trips may hold two plies
    (empty when they may not: the one-ply values apply)."""
    model = trip_model(instance)
    if not model.enabled:
        return {}
    out: Relief = {}
    for a, ia, b, ib in trip_pairs(instance, model):
        oa, ob = instance.option(a, ia), instance.option(b, ib)
        ab, ba = model.second_place_s(a, oa, b, ob), model.second_place_s(b, ob, a, oa)
        cost = oa.pick_s + ob.pick_s + min(oa.place_s + ab + ob.return_s[0], ob.place_s + ba + oa.return_s[0])
        for (p, ip, o), second, after in (
            ((a, ia, oa), ba, ab + ob.return_s[0]),
            ((b, ib, ob), ab, ba + oa.return_s[0]),
        ):
            place, post, work = out.get((p, ip), (o.place_s, _max_return(o), o.cycle_s(o.robots[0])))
            out[p, ip] = (min(place, second), min(post, after), min(work, cost / 2))
    return out


def _place(o: Option, ply: str, relief: Relief) -> float:
    return relief[ply, o.index][0] if (ply, o.index) in relief else o.place_s


def _post(o: Option, ply: str, relief: Relief) -> float:
    return relief[ply, o.index][1] if (ply, o.index) in relief else _max_return(o)


def _work(o: Option, ply: str, robot: str, relief: Relief) -> float:
    """Least work of ``robot`` on ``ply`` with option ``o`` (0 if it takes no part)."""
    if robot not in o.robots:
        return 0.0
    return relief[ply, o.index][2] if (ply, o.index) in relief else o.cycle_s(robot)


@dataclass(frozen=True)
class Bounds:
    """The individual relaxations (seconds) and their maximum, the bound a gap is measured against."""

    table_s: float
    precedence_s: float
    load_s: float
    assignment_s: float = 0.0
    cpsat_s: float | None = None
    #: the trip cover (two plies per trip only; None: one ply per trip, the assignment is exact then)
    cover_s: float | None = None
    #: under the workspace model: CP-SAT's proven bound of the relaxation with the conflicting phase
    #: pairs (core.planning.cpsat.workspace_bound; None: not computed or the model is off)
    workspace_s: float | None = None

    @property
    def best_s(self) -> float:
        return max(
            self.table_s,
            self.precedence_s,
            self.load_s,
            self.assignment_s,
            self.cpsat_s or 0.0,
            self.cover_s or 0.0,
            self.workspace_s or 0.0,
        )

    def as_dict(self) -> dict[str, float | None]:
        return {
            "table_s": self.table_s,
            "precedence_s": self.precedence_s,
            "load_s": self.load_s,
            "assignment_s": self.assignment_s,
            "cpsat_s": self.cpsat_s,
            "cover_s": self.cover_s,
            "workspace_s": self.workspace_s,
            "best_s": self.best_s,
        }


def _max_return(opt: Option) -> float:
    return max(opt.return_s)


def tails(
    instance: Instance, order: list[str] | None = None, relief: Relief | None = None
) -> dict[str, float]:
    """Per ply: the least time from the start of its place to the makespan (its chain of successors)."""
    order = order or instance.layup_order()
    relief = trip_relief(instance) if relief is None else relief
    succ: dict[str, list[str]] = {p: [] for p in instance.plies}
    for before, after in instance.precedence:
        succ[before].append(after)
    tail: dict[str, float] = {}
    for ply in reversed(order):
        after = max((tail[s] for s in succ[ply]), default=0.0)
        tail[ply] = min(
            _place(o, ply, relief) + max(_post(o, ply, relief), after) for o in instance.options_of(ply)
        )
    return tail


def table_bound(instance: Instance, tail: dict[str, float] | None = None) -> float:
    """Jackson's rule on the table: picks in decreasing tail order, the latest pick end + tail."""
    tail = tail or tails(instance)
    pick = {p: min(o.pick_s for o in instance.options_of(p)) for p in instance.plies}
    clock, best = 0.0, 0.0
    for ply in sorted(instance.plies, key=lambda p: -tail[p]):
        clock += pick[ply]
        best = max(best, clock + tail[ply])
    return best


def precedence_bound(
    instance: Instance,
    order: list[str] | None = None,
    tail: dict[str, float] | None = None,
    relief: Relief | None = None,
) -> float:
    """Longest dependency chain: earliest place start of each ply plus its tail."""
    order = order or instance.layup_order()
    relief = trip_relief(instance) if relief is None else relief
    tail = tail or tails(instance, order, relief)
    place_end: dict[str, float] = {}
    best = 0.0
    for ply in order:
        opts = instance.options_of(ply)
        ready = max((place_end[b] for b in instance.predecessors(ply)), default=0.0)
        start = max(min(o.pick_s for o in opts), ready)
        place_end[ply] = start + min(_place(o, ply, relief) for o in opts)
        best = max(best, start + tail[ply])
    return best


def load_bound(instance: Instance, relief: Relief | None = None) -> float:
    """Robot-seconds shared evenly, or what one robot must carry alone, whichever is larger."""
    relief = trip_relief(instance) if relief is None else relief
    total = 0.0
    forced = dict.fromkeys(instance.robots, 0.0)
    for ply in instance.plies:
        opts = instance.options_of(ply)
        total += min(sum(_work(o, ply, r, relief) for r in o.robots) for o in opts)
        for r in instance.robots:
            if all(r in o.robots for o in opts):
                forced[r] += min(_work(o, ply, r, relief) for o in opts)
    return max(total / len(instance.robots), *forced.values())


ASSIGNMENT_GRID_S = 0.01
ASSIGNMENT_MAX_CELLS = 400_000  # the grid coarsens beyond this (each ply loses < one cell)


def balanced_assignment(instance: Instance, relief: Relief | None = None) -> tuple[float, dict[str, int]]:
    """Two robots: min over option choices of max(load R1, load R2), and one choice attaining it.

    ``best[k]`` = least R2 load reachable with R1 load ``k`` grid cells, ply by ply (numpy, vectorised);
    the choice is traced back. Not applicable (other robot counts): ``(0.0, {})``.
    """
    import numpy as np

    if len(instance.robots) != 2 or not instance.plies:
        return 0.0, {}
    r1, r2 = instance.robots
    relief = trip_relief(instance) if relief is None else relief
    plies = instance.plies
    most = sum(
        max(_work(o, p, r1, relief) for o in opts) for p, opts in zip(plies, instance.options, strict=True)
    )
    cell = max(ASSIGNMENT_GRID_S, most / ASSIGNMENT_MAX_CELLS)
    per_ply = [
        [(int(_work(o, p, r1, relief) // cell), _work(o, p, r2, relief)) for o in opts]
        for p, opts in zip(plies, instance.options, strict=True)
    ]
    size = sum(max(a for a, _ in opts) for opts in per_ply) + 1
    best = np.full(size, np.inf)
    best[0] = 0.0
    choices = []
    for opts in per_ply:
        nxt = np.full(size, np.inf)
        pick = np.zeros(size, dtype=np.int16)
        for k, (a, b) in enumerate(opts):
            cand = best[: size - a] + b
            better = cand < nxt[a:]
            nxt[a:][better] = cand[better]
            pick[a:][better] = k
        choices.append(pick)
        best = nxt
    value = np.maximum(np.arange(size) * cell, best)
    at = int(np.argmin(value))
    bound = float(value[at])
    chosen: dict[str, int] = {}
    for ply, opts, pick, grid in zip(
        reversed(instance.plies),
        reversed(instance.options),
        reversed(choices),
        reversed(per_ply),
        strict=True,
    ):
        k = int(pick[at])
        chosen[ply] = opts[k].index
        at -= grid[k][0]
    return bound, chosen


def assignment_bound(instance: Instance) -> float:
    """Two robots: the least possible work of the busier robot (0 if not applicable)."""
    return balanced_assignment(instance)[0]


#: HiGHS time limit of the trip cover (its dual bound holds whenever it stops)
COVER_TIME_S = 2.0
#: HiGHS works in floating point with feasibility tolerances ~1e-7 per row: the bound is lowered by
#: this share of the total robot time (plus 1 ms) so a tolerance never lifts it above the true value
COVER_TOLERANCE = 1e-6


@dataclass(frozen=True)
class TripCover:
    """The trip cover bound and a partition attaining the MILP's best solution (a warm-start hint):
    the option per ply and the trips as (first placed, second placed)."""

    bound_s: float
    options: dict[str, int] = field(default_factory=dict)
    trips: tuple[tuple[str, str], ...] = ()
    optimal: bool = False


_COVER_CACHE: list[tuple[Instance, TripCover]] = []


def _unit_cost(model: TripModel, a: str, oa: Option, b: str, ob: Option) -> tuple[float, bool]:
    """Least robot time of a trip of ``a`` and ``b`` (pick both, place both, one return) and whether
    ``a`` is placed first in it."""
    ab = oa.place_s + model.second_place_s(a, oa, b, ob) + ob.return_s[0]
    ba = ob.place_s + model.second_place_s(b, ob, a, oa) + oa.return_s[0]
    return oa.pick_s + ob.pick_s + min(ab, ba), ab <= ba


def trip_cover(instance: Instance, time_limit_s: float = COVER_TIME_S) -> TripCover | None:
    """Least busier-robot time over every partition of the plies into single plies and two-ply trips
    (None: trips are off or no pair may share one, :func:`balanced_assignment` covers that case).

    Rows: each ply in exactly one unit; ``L >= Σ cost of robot r's units`` per robot. Columns: one per
    (ply, option) alone — a team option loads every robot it uses — and one per pair the trip rules
    accept (every one, not only the CP-SAT model's candidates). Minimise ``L``.
    """
    for inst, cover in _COVER_CACHE:
        if inst is instance:
            return cover
    model = trip_model(instance)
    pairs = trip_pairs(instance, model) if instance.plies else []
    if not pairs:
        return None
    import numpy as np
    from scipy.optimize import Bounds as VarBounds
    from scipy.optimize import LinearConstraint, milp
    from scipy.sparse import coo_matrix

    robots = list(instance.robots)
    row = {p: i for i, p in enumerate(instance.plies)}
    units: list[tuple[tuple[tuple[str, int], ...], dict[str, float]]] = []
    for ply, opts in zip(instance.plies, instance.options, strict=True):
        units += [(((ply, o.index),), {r: o.cycle_s(r) for r in o.robots}) for o in opts]
    for a, ia, b, ib in pairs:
        oa, ob = instance.option(a, ia), instance.option(b, ib)
        cost, a_first = _unit_cost(model, a, oa, b, ob)
        order = ((a, ia), (b, ib)) if a_first else ((b, ib), (a, ia))
        units.append((order, {oa.robots[0]: cost}))
    n, m = len(units), len(row)
    rows, cols, vals = [], [], []
    for j, (members, cost) in enumerate(units):
        for ply, _ in members:
            rows.append(row[ply])
            cols.append(j)
            vals.append(1.0)
        for r, c in cost.items():
            rows.append(m + robots.index(r))
            cols.append(j)
            vals.append(c)
    for k in range(len(robots)):
        rows.append(m + k)
        cols.append(n)
        vals.append(-1.0)
    a_mat = coo_matrix((vals, (rows, cols)), shape=(m + len(robots), n + 1)).tocsr()
    lo = np.concatenate([np.ones(m), np.full(len(robots), -np.inf)])
    hi = np.concatenate([np.ones(m), np.zeros(len(robots))])
    objective = np.zeros(n + 1)
    objective[n] = 1.0
    res = milp(
        objective,
        constraints=LinearConstraint(a_mat, lo, hi),
        integrality=np.concatenate([np.ones(n), [0]]),
        bounds=VarBounds(np.zeros(n + 1), np.concatenate([np.ones(n), [np.inf]])),
        options={"time_limit": max(0.05, time_limit_s), "mip_rel_gap": 1e-7},
    )
    dual = getattr(res, "mip_dual_bound", None)
    if dual is None or not np.isfinite(dual):
        dual = res.fun if res.status == 0 and res.fun is not None else 0.0
    total = sum(max(c.values()) for _, c in units[: sum(len(o) for o in instance.options)])
    bound = max(0.0, float(dual) - COVER_TOLERANCE * total - 1e-3)
    options: dict[str, int] = {}
    trips: list[tuple[str, str]] = []
    if res.x is not None:
        for j in np.flatnonzero(res.x[:n] > 0.5):
            members = units[j][0]
            options.update(dict(members))
            if len(members) == 2:
                trips.append((members[0][0], members[1][0]))
    cover = TripCover(bound, options, tuple(trips), res.status == 0)
    _COVER_CACHE[:] = [*_COVER_CACHE[-7:], (instance, cover)]
    return cover


def compute_bounds(instance: Instance) -> Bounds:
    """All cheap relaxations (microseconds to milliseconds; the trip cover up to COVER_TIME_S)."""
    if not instance.plies:
        return Bounds(0.0, 0.0, 0.0)
    order = instance.layup_order()
    relief = trip_relief(instance)
    tail = tails(instance, order, relief)
    cover = trip_cover(instance)
    return Bounds(
        float(table_bound(instance, tail)),
        float(precedence_bound(instance, order, tail, relief)),
        float(load_bound(instance, relief)),
        balanced_assignment(instance, relief)[0],
        cover_s=None if cover is None else cover.bound_s,
    )


def lower_bound(instance: Instance) -> float:
    """A makespan no valid schedule of ``instance`` can beat (seconds), from the cheap relaxations."""
    return compute_bounds(instance).best_s


def gap(makespan_s: float, bound_s: float | None) -> float | None:
    """``makespan / bound - 1`` (0 = proven optimal); None without a positive bound."""
    if not bound_s or bound_s <= 0:
        return None
    return max(0.0, makespan_s / bound_s - 1.0)
