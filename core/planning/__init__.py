"""Planning approaches, by name, behind one call.

Each approach module exposes ``solve(instance, *, approach, engine, time_limit_s, seed=None, **settings)
-> Schedule`` (``seed`` an earlier schedule a solver may start from; ``settings`` such as ``target_gap``
and ``lower_bound_s`` are used by the approaches they concern). :func:`solve` dispatches by name, so the
commands, the add-on and the benchmarks never import an engine directly.
"""

from __future__ import annotations

import importlib

from ..model.instance import Instance
from ..model.schedule import Schedule
from .kinds import ENGINES, Approach, Engine, Status

#: approach -> module (relative to this package) that implements it
APPROACHES: dict[Approach, str] = {
    Approach.TRADITIONAL: ".traditional",
    Approach.SIMPLE: ".enhsp_models",
    Approach.PARALLEL: ".enhsp_models",
    Approach.OPTIMAL: ".cpsat",
}

__all__ = ["APPROACHES", "ENGINES", "Approach", "Engine", "Status", "solve"]


def solve(
    approach: str,
    instance: Instance,
    *,
    engine: str | None = None,
    time_limit_s: float = 60.0,
    seed: Schedule | None = None,
    **settings: object,
) -> Schedule:
    """Solve ``instance`` with ``approach``; the result is not yet checked (see
    core.checks.schedule_check)."""
    if approach not in APPROACHES:
        raise ValueError(f"unknown approach {approach!r}; choose one of {', '.join(APPROACHES)}")
    approach = Approach(approach)
    if engine is not None and engine not in ENGINES[approach]:
        raise ValueError(f"approach {approach} runs with {', '.join(ENGINES[approach])}, not {engine!r}")
    engine = Engine(engine) if engine is not None else ENGINES[approach][0]
    module = importlib.import_module(APPROACHES[approach], __package__)
    return module.solve(
        instance, approach=approach, engine=engine, time_limit_s=time_limit_s, seed=seed, **settings
    )
