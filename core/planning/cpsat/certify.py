"""From the rounded model's proven bound to a certified bound of the real instance.

Rounding every duration up can lengthen a critical path by at most the rounding of one pick, one
place (from the table or, in a two-ply trip, from the other drop) and one return per ply (a path never
holds two returns of one ply), so the real optimum is at least ``bound`` minus that total
(:func:`rounding_slack_s`).
"""

from __future__ import annotations

import math
from dataclasses import replace

from ...model.instance import Instance
from ..bounds import Bounds, compute_bounds
from .jobs import TICKS_PER_S, ModelData, model_data
from .phase import run
from .warm_start import best_list_schedule


def rounding_slack_s(data: ModelData) -> float:
    """Most the rounded-up durations can add to any critical path: per ply its pick, place and one
    return, for the worst of its options."""

    def up(ticks: int, seconds: float) -> float:
        return max(0.0, ticks / TICKS_PER_S - seconds)

    second: dict[tuple[str, int], float] = {}  # the rounding of a ply's drop-to-drop places (trips)
    for t in data.trips:
        for key, ticks, real in (
            ((t.b, t.option_b), t.second_ab, t.second_ab_s),
            ((t.a, t.option_a), t.second_ba, t.second_ba_s),
        ):
            second[key] = max(second.get(key, 0.0), up(ticks, real))
    total = 0.0
    for ply in data.instance.plies:
        worst = 0.0
        for job in data.jobs[ply]:
            o = data.instance.option(ply, job.option)
            worst = max(
                worst,
                up(job.pick, o.pick_s)
                + max(up(job.place, o.place_s), second.get((ply, job.option), 0.0))
                + max(up(t, r) for t, r in zip(job.returns, o.return_s, strict=True)),
            )
        total += worst
    return total


def certified_s(bound_ticks: float, data: ModelData) -> float:
    """Real-time bound from the rounded model's proven bound."""
    return max(0.0, math.floor(bound_ticks + 1e-9) / TICKS_PER_S - rounding_slack_s(data) - 1e-9)


def relaxation_bound(instance: Instance, *, time_limit_s: float, hint_bound_s: float = 0.0) -> float:
    """CP-SAT's proven bound of the model without spatial rules: valid for every approach's schedule."""
    data = model_data(instance, spatial=False)
    if not data.trips_complete:  # the model misses some two-ply trips: its bound is not the instance's
        return 0.0
    timing, _ = best_list_schedule(data)
    return certified_s(run(data, timing, hint_bound_s, time_limit_s).bound_ticks, data)


#: under the workspace model, books of at most this many plies get the workspace bound even without
#: a bound time (CP-SAT proves their relaxation in seconds); larger ones only with ``time_limit_s > 0``
WORKSPACE_AUTO_PLIES = 12
WORKSPACE_AUTO_S = 5.0


def certified_bounds(instance: Instance, time_limit_s: float = 0.0) -> Bounds:
    """The cheap relaxations of :mod:`core.planning.bounds`, CP-SAT's certified bound of the model
    without spatial rules when ``time_limit_s > 0``, and under the workspace model the workspace bound
    (core.planning.cpsat.workspace_bound: small books always, others when ``time_limit_s > 0``). Every
    figure holds for every approach's schedule under the instance's rules."""
    from .workspace_bound import applies, workspace_bound

    cheap = compute_bounds(instance)
    if not instance.plies:
        return cheap
    ws_time = time_limit_s if time_limit_s > 0 else WORKSPACE_AUTO_S
    if applies(instance) and (time_limit_s > 0 or len(instance.plies) <= WORKSPACE_AUTO_PLIES):
        found = workspace_bound(instance, ws_time)
        cheap = replace(cheap, workspace_s=None if found is None else found.bound_s)
    if time_limit_s <= 0:
        return cheap
    return replace(
        cheap, cpsat_s=relaxation_bound(instance, time_limit_s=time_limit_s, hint_bound_s=cheap.best_s)
    )


def lower_bound(instance: Instance, time_limit_s: float = 0.0) -> float:
    """A makespan no valid schedule of ``instance`` can beat (seconds)."""
    return certified_bounds(instance, time_limit_s).best_s
