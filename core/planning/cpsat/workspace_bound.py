"""A certified lower bound of the makespan under the workspace model (issue 20, item 4).

The relaxations of :mod:`core.planning.bounds` ignore the workspace rule, so under
``--workspace-model`` nobody knew whether a gap lay in the schedule or in the bound. This bound is
CP-SAT's proven objective bound of a *relaxation* of every schedule that keeps the workspace model's
conflicting phase pairs apart (:func:`core.checks.workspace.phase_conflicts`, every option of every
ply, nothing dominated away): the table holds one pick at a time, a robot does one job at a time, the
dependency order, and no two conflicting phases of different robots at once. The conservative spatial
rules of the optimal model (axis spans, region pairs) are left out, and so is any pair the motion check
learnt (they only remove schedules), so the bound holds for every approach's workspace-model plan.

**Why flooring makes it sound** (no rounding slack needed). Map a real schedule to ticks
(:data:`TICKS_PER_S`) by ``floor(t / tick)`` and give every fixed duration its floor: since ``floor(x) + floor(y) <= floor(x + y)``
an action's tick end never passes the floor of its real end, so every "ends before it starts" of the
real schedule holds in ticks (table, robots, dependencies). A phase segment's offset from its
anchor (place start, return start) is rounded *down* where it ends and *up* where it starts, so each
tick segment lies inside the floor of the real one and two segments the real schedule keeps apart stay
apart (``floor(x) + ceil(y) >= floor(x + y)``); a segment that rounding leaves empty is dropped (fewer
constraints: still a relaxation). Waiting is allowed where the real schedule may wait: holding at the
table before the place (the hold phase grows) and at the tool before the return (the drape grows). So
the floored schedule is a solution of this model with makespan at most ``floor(M / tick)``, and
CP-SAT's proven bound ``B`` (ticks) gives ``M >= B * tick``. The tick is 0.1 s, not the planners'
10 ms: the floors then cost at most 0.1 s per duration on the critical path, and CP-SAT proves the
relaxation of small cells in seconds where at 10 ms it did not within a minute (4 plies).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ortools.sat.python import cp_model

from ...checks.phases import Phase, PhaseKey, segments
from ...checks.workspace import enforced, phase_conflicts
from ...model.instance import Instance, Option
from .jobs import phase_groups
from .phase import NUM_WORKERS

#: ticks per second of the relaxation (the floors hold for any tick; coarser ticks search faster)
TICKS_PER_S = 10


def down(seconds: float) -> int:
    """Ticks never above ``floor(s / tick)`` (float noise rounds further down: weaker, still valid)."""
    return max(0, math.floor(seconds * TICKS_PER_S - 1e-6))


def up(seconds: float) -> int:
    """Ticks never below ``ceil(s / tick)``."""
    return max(0, math.ceil(seconds * TICKS_PER_S + 1e-6))


def _transport_s(o: Option) -> float:
    return o.place_s if o.transport_s is None else min(o.place_s, o.transport_s)


def segment_offsets(o: Option, robot: str, phase: Phase, k: int) -> tuple[str, int, int | None] | None:
    """Tick offsets of segment ``k`` of ``phase``: (anchor, start offset, end offset), anchors ``pick``
    (pick start), ``place`` (place start) or ``return`` (return start); end None: the segment ends at
    the next anchor (hold: the place start, drape: the return start). None: rounding leaves it empty."""
    n = segments(phase)
    if phase is Phase.HOLD:
        return "pick", 0, None
    if phase is Phase.TRANSPORT:
        t = _transport_s(o)
        a, b = up(t * k / n), down(t * (k + 1) / n)
        return ("place", a, b) if b > a else None
    if phase is Phase.DRAPE:
        a = up(_transport_s(o))
        return ("place", a, None) if a <= down(o.place_s) else None
    r = o.return_of(robot)
    a, b = up(r * k / n), down(r * (k + 1) / n)
    return ("return", a, b) if b > a else None


@dataclass(frozen=True)
class WorkspaceBound:
    """The bound (seconds), CP-SAT's status and the model's size."""

    bound_s: float
    status: str
    phase_pairs: int
    wall_s: float
    #: the relaxation's best schedule, when CP-SAT proved it optimal (its makespan equals the bound)
    optimal: bool


def applies(instance: Instance) -> bool:
    """The workspace model is on and has its geometry, with one ply per trip (two-ply trips are not
    modelled with the workspace phases)."""
    return bool(instance.plies) and enforced(instance) and not instance.two_per_trip


def workspace_bound(instance: Instance, time_limit_s: float = 5.0) -> WorkspaceBound | None:
    """CP-SAT's proven bound of the relaxation above (None: the workspace model does not apply)."""
    if not applies(instance):
        return None
    pairs = phase_conflicts(instance)
    m = cp_model.CpModel()
    b = _Relaxation(instance, m, horizon=_horizon(instance))
    b.build()
    for group in phase_groups(tuple(pairs)):
        ivs = [b.phase(k) for k in group]
        ivs = [iv for iv in ivs if iv is not None]
        if len(ivs) > 1:
            m.add_no_overlap(ivs)
    m.minimize(b.makespan)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = max(0.05, time_limit_s)
    solver.parameters.num_workers = NUM_WORKERS
    status = solver.solve(m)
    if status == cp_model.INFEASIBLE or status == cp_model.MODEL_INVALID:
        # every real schedule floors to a solution and the traditional plan is one: only a bug gets here
        raise AssertionError(f"workspace bound of {instance.name}: CP-SAT calls the relaxation {status}")
    ticks = math.ceil(solver.best_objective_bound - 1e-6)
    return WorkspaceBound(
        max(0.0, ticks / TICKS_PER_S),
        solver.status_name(status),
        len(pairs),
        solver.wall_time,
        status == cp_model.OPTIMAL,
    )


def _horizon(instance: Instance) -> int:
    """Every ply one after another, slowest option, plus slack: no optimum lies beyond it."""
    return sum(
        max(up(o.pick_s) + up(o.place_s) + max(up(r) for r in o.return_s) for o in opts)
        for opts in instance.options
    ) + len(instance.plies)


@dataclass
class _Relaxation:
    """The variables of the relaxation: per ply its pick and place starts and the option chosen, per
    ply and robot its return start; per option and robot its job (pick start to return end)."""

    instance: Instance
    m: Any
    horizon: int

    def build(self) -> None:
        inst, m, h = self.instance, self.m, self.horizon
        self.ps = {p: m.new_int_var(0, h, f"ps_{p}") for p in inst.plies}
        self.ls = {p: m.new_int_var(0, h, f"ls_{p}") for p in inst.plies}
        self.rs: dict[tuple[str, str], Any] = {}
        self.use: dict[tuple[str, int], Any] = {}
        self.makespan = m.new_int_var(0, h, "makespan")
        self._phases: dict[PhaseKey, Any] = {}
        picks, jobs = [], {r: [] for r in inst.robots}
        load = {r: [] for r in inst.robots}
        for p, opts in zip(inst.plies, inst.options, strict=True):
            lits = [m.new_bool_var(f"use_{p}_{o.index}") for o in opts]
            m.add_exactly_one(lits)
            for o, lit in zip(opts, lits, strict=True):
                self.use[p, o.index] = lit
                pick, place = down(o.pick_s), down(o.place_s)
                picks.append(
                    m.new_optional_fixed_size_interval_var(self.ps[p], pick, lit, f"pick_{p}_{o.index}")
                )
                m.add(self.ls[p] >= self.ps[p] + pick).only_enforce_if(lit)
                for r in o.robots:
                    rs = self._rs(p, r)
                    ret = down(o.return_of(r))
                    m.add(rs >= self.ls[p] + place).only_enforce_if(lit)
                    m.add(self.makespan >= rs + ret).only_enforce_if(lit)
                    size = m.new_int_var(0, h, f"job_{p}_{o.index}_{r}")
                    jobs[r].append(
                        m.new_optional_interval_var(self.ps[p], size, rs + ret, lit, f"j_{p}_{o.index}_{r}")
                    )
                    load[r].append(lit * (pick + place + ret))
        m.add_no_overlap(picks)
        for r in inst.robots:
            m.add_no_overlap(jobs[r])
            if load[r]:  # redundant: a robot's jobs fit before the makespan
                m.add(self.makespan >= sum(load[r]))
        for before, after in inst.precedence:
            place = sum(self.use[before, o.index] * down(o.place_s) for o in inst.options_of(before))
            m.add(self.ls[after] >= self.ls[before] + place)

    def _rs(self, ply: str, robot: str):
        if (ply, robot) not in self.rs:
            self.rs[ply, robot] = self.m.new_int_var(0, self.horizon, f"rs_{ply}_{robot}")
        return self.rs[ply, robot]

    def phase(self, key: PhaseKey):
        """The optional interval of one phase segment (None: rounding left it empty)."""
        if key in self._phases:
            return self._phases[key]
        ply, option, robot, phase, k = key
        o = self.instance.option(ply, option)
        offsets = segment_offsets(o, robot, phase, k)
        iv = None
        if offsets is not None:
            anchor, a, b = offsets
            lit, m = self.use[ply, option], self.m
            base = {"pick": self.ps[ply], "place": self.ls[ply], "return": self._rs(ply, robot)}[anchor]
            name = f"{phase}_{ply}_{option}_{robot}_{k}"
            if b is not None:
                iv = m.new_optional_fixed_size_interval_var(base + a, b - a, lit, name)
            else:  # hold until the place starts, drape until the return starts: waiting included
                end = self.ls[ply] if phase is Phase.HOLD else self._rs(ply, robot)
                size = m.new_int_var(0, self.horizon, f"size_{name}")
                iv = m.new_optional_interval_var(base + a, size, end, lit, name)
        self._phases[key] = iv
        return iv
