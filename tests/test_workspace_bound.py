"""The certified lower bound under the workspace model (core.planning.cpsat.workspace_bound) never
exceeds the true optimum, found here by an independent exhaustive search over small random cells.

The exhaustive search works in real time (no ticks): for every choice of options it resolves the
disjunctions (table, robots, conflicting phase pairs of core.checks.workspace) by branching on each one
the earliest-start schedule violates, the earliest starts of a branch being the longest paths of its
difference constraints (Bellman-Ford). Every feasible schedule obeys one side of every disjunction, so
the least leaf is the optimum.
"""

from __future__ import annotations

import random
from itertools import product

import pytest
from plyteam.core.checks.phases import Phase, segments
from plyteam.core.checks.workspace import phase_conflicts
from plyteam.core.model.instance import Instance, Option, Rail
from plyteam.core.planning.bounds import lower_bound
from plyteam.core.planning.cpsat.workspace_bound import TICKS_PER_S, workspace_bound

RAILS = (
    Rail((-2000.0, -2200.0, 0.0), (1.0, 0.0, 0.0), 1000.0),
    Rail((-2000.0, 2200.0, 0.0), (1.0, 0.0, 0.0), 1000.0),
)


#: the rest of a pose the plan schema asks for (plan.schema.json $defs grip / drop): flat on the table,
#: face up on the tool; the bound and the schedules read only the positions
GRIP_FRAME = {"uv_mm": [0.0, 0.0], "angle_deg": 0.0, "normal": [0.0, 0.0, 1.0], "direction": [1.0, 0.0, 0.0]}
DROP_FRAME = {"normal": [0.0, 0.0, 1.0], "direction": [1.0, 0.0, 0.0]}


def _option(index: int, robot: str, rng: random.Random, drop_x: float, drop_y: float) -> Option:
    g = f"{robot}.G1"
    side = -1 if robot == "R1" else 1
    place = round(rng.uniform(4, 14), 3)
    return Option(
        index,
        (robot,),
        (g,),
        "single",
        round(rng.uniform(0.5, 3), 3),
        place,
        (round(rng.uniform(2, 9), 3),),
        axis_mm=(drop_x + 2000.0,),
        grips=({"gripper": g, "position_mm": [-1500.0, side * 150.0, 900.0], **GRIP_FRAME},),
        drops=({"gripper": g, "position_mm": [drop_x, drop_y, 1800.0], **DROP_FRAME},),
        transport_s=round(place * rng.uniform(0.3, 0.9), 3),
        payload_mm=100.0,
    )


def random_cell(seed: int, plies: int) -> Instance:
    rng = random.Random(seed)
    names = tuple(f"P{i}" for i in range(plies))
    options = []
    for _ in names:
        x, y = rng.uniform(-600, 2600), rng.uniform(-500, 500)
        robots = rng.choice((("R1",), ("R2",), ("R1", "R2"), ("R1", "R2")))
        options.append(tuple(_option(i, r, rng, x, y) for i, r in enumerate(robots)))
    prec = tuple((a, b) for i, a in enumerate(names) for b in names[i + 1 :] if rng.random() < 0.15)
    return Instance(
        f"random{seed}",
        ("R1", "R2"),
        names,
        tuple(options),
        prec,
        table_axis_mm=(500.0, 500.0),
        safety_distance_mm=500.0,
        rails=RAILS,
        workspace_model=True,
    )


# ------------------------------------------------------------------ the exhaustive search, in real time


def _endpoints(o: Option, ply: str, robot: str, phase: Phase, k: int):
    """(start node, offset), (end node, offset) of a phase segment in real seconds."""
    n = segments(phase)
    t = o.place_s if o.transport_s is None else min(o.place_s, o.transport_s)
    if phase is Phase.HOLD:
        return (("ps", ply), 0.0), (("ls", ply), 0.0)
    if phase is Phase.TRANSPORT:
        return (("ls", ply), t * k / n), (("ls", ply), t * (k + 1) / n)
    if phase is Phase.DRAPE:
        return (("ls", ply), t), (("rs", ply, robot), 0.0)
    r = o.return_of(robot)
    return (("rs", ply, robot), r * k / n), (("rs", ply, robot), r * (k + 1) / n)


def _longest(nodes: list, edges: list) -> dict | None:
    """Earliest times t[v] >= t[u] + w from 0 (None: a positive cycle, no schedule)."""
    t = dict.fromkeys(nodes, 0.0)
    for _ in range(len(nodes) + 1):
        changed = False
        for u, v, w in edges:
            if t[u] + w > t[v] + 1e-9:
                t[v] = t[u] + w
                changed = True
        if not changed:
            return t
    return None


def brute_force_optimum(inst: Instance) -> float:
    conflicts = phase_conflicts(inst)
    best = float("inf")
    for choice in product(*inst.options):
        chosen = dict(zip(inst.plies, choice, strict=True))
        nodes, edges, disj = [], [], []
        for p, o in chosen.items():
            nodes += [("ps", p), ("ls", p)] + [("rs", p, r) for r in o.robots]
            edges.append((("ps", p), ("ls", p), o.pick_s))
            for r in o.robots:
                edges.append((("ls", p), ("rs", p, r), o.place_s))
                edges.append((("rs", p, r), "M", o.return_of(r)))
        nodes.append("M")
        for a, b in inst.precedence:
            edges.append((("ls", a), ("ls", b), chosen[a].place_s))
        plies = list(chosen)
        for i, p in enumerate(plies):
            for q in plies[i + 1 :]:
                op, oq = chosen[p], chosen[q]
                disj.append(((("ps", p), ("ps", q), op.pick_s), (("ps", q), ("ps", p), oq.pick_s)))
                for r in set(op.robots) & set(oq.robots):
                    disj.append(
                        (
                            (("rs", p, r), ("ps", q), op.return_of(r)),
                            (("rs", q, r), ("ps", p), oq.return_of(r)),
                        )
                    )
        for x, y in conflicts:
            if chosen[x[0]].index != x[1] or chosen[y[0]].index != y[1]:
                continue
            (xs, xso), (xe, xeo) = _endpoints(chosen[x[0]], x[0], x[2], x[3], x[4])
            (ys, yso), (ye, yeo) = _endpoints(chosen[y[0]], y[0], y[2], y[3], y[4])
            disj.append(((xe, ys, xeo - yso), (ye, xs, yeo - xso)))
        best = _branch(nodes, edges, disj, best)
    return best


def _branch(nodes: list, edges: list, disj: list, best: float) -> float:
    """The least makespan below ``best`` of the schedules obeying ``edges`` and one side of each
    disjunction (``best`` if none is shorter)."""
    t = _longest(nodes, edges)
    if t is None or t["M"] >= best - 1e-9:
        return best
    for alt in disj:
        if not any(t[v] >= t[u] + w - 1e-9 for u, v, w in alt):
            for side in alt:
                best = _branch(nodes, [*edges, side], disj, best)
            return best
    return t["M"]


# ------------------------------------------------------------------------------------------------ tests


def test_the_brute_force_finds_the_hand_worked_optimum_of_two_crossing_plies():
    """Two plies, one option each; their transports and drapes conflict whichever way round (hand
    check of the exhaustive search itself): R1 picks and carries far while R2 must wait."""
    rng = random.Random(0)
    a = _option(0, "R1", rng, 0.0, 0.0)
    b = _option(0, "R2", rng, 0.0, 0.0)  # the same drop: every phase but the far ends conflicts
    inst = Instance(
        "same-drop",
        ("R1", "R2"),
        ("A", "B"),
        ((a,), (b,)),
        (),
        table_axis_mm=(500.0, 500.0),
        safety_distance_mm=500.0,
        rails=RAILS,
        workspace_model=True,
    )
    pairs = {(x[3], y[3]) for x, y in phase_conflicts(inst)}
    assert (Phase.DRAPE, Phase.DRAPE) in pairs and (Phase.TRANSPORT, Phase.DRAPE) in pairs
    # worked by hand: doing the plies strictly one after the other is feasible, and no schedule is
    # shorter than the longer of the two cycles
    opt = brute_force_optimum(inst)
    whole = [o.pick_s + o.place_s + o.return_s[0] for o in (a, b)]
    assert opt <= sum(whole) + 1e-9  # strictly one after the other is always feasible
    assert opt >= max(whole) - 1e-9
    bound = workspace_bound(inst, 10)
    assert bound is not None and bound.bound_s <= opt + 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
def test_the_workspace_bound_never_exceeds_the_brute_force_optimum(seed):
    inst = random_cell(seed, 4 if seed % 3 else 5)
    assert phase_conflicts(inst)  # the workspace rule matters in every case
    opt = brute_force_optimum(inst)
    got = workspace_bound(inst, 20)
    assert got is not None
    assert got.bound_s <= opt + 1e-9, (got, opt)
    # small enough for CP-SAT to prove its relaxation's optimum; the floors lose at most a tick per
    # duration (pick, place, return) of each ply on the critical path, so the bound is tight
    assert got.optimal
    assert got.bound_s >= opt - 3 * len(inst.plies) / TICKS_PER_S - 1e-9, (got, opt)
    assert got.bound_s > lower_bound(inst) or opt - lower_bound(inst) < 3 * len(inst.plies) / TICKS_PER_S


@pytest.mark.slow
def test_a_workspace_plan_is_measured_against_the_workspace_bound():
    from plyteam.core.planning.run import plan_instance

    inst = random_cell(1, 4)
    opt = brute_force_optimum(inst)
    doc = plan_instance(inst, approach="optimal", time_limit_s=10, workspace_model=True)
    pl = doc["planner"]
    assert doc["makespan_s"] >= opt - 1e-6  # no plan beats the exhaustive optimum
    assert opt - 3 * len(inst.plies) / TICKS_PER_S <= pl["workspace_bound_s"] <= opt + 1e-9
    assert pl["lower_bound_s"] == pytest.approx(max(pl["workspace_bound_s"], lower_bound(inst)), abs=1e-6)
    assert pl["lower_bound_s"] > lower_bound(inst)  # the workspace bound lifted it (35.2 -> ~46.7 s)
    assert pl["gap"] == pytest.approx(doc["makespan_s"] / pl["lower_bound_s"] - 1, abs=1e-6)
