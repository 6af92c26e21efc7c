"""Planning approaches, by name, behind one call.

Each approach module exposes ``solve(instance, *, engine, time_limit_s, seed=None) -> Schedule``
(``seed`` an earlier schedule a solver may start from). :func:`solve` dispatches by name, so the
commands, the add-on and the benchmarks never import an engine directly.
"""

from __future__ import annotations

import importlib

from ..instance import Instance
from ..schedule import Schedule

#: approach name -> module (relative to this package) that implements it
APPROACHES: dict[str, str] = {
    "traditional": ".traditional",
    "simple": ".enhsp_models",
    "parallel": ".enhsp_models",
    "optimal": ".cpsat",
}

#: engines an approach accepts; the first is the default
ENGINES: dict[str, tuple[str, ...]] = {
    "traditional": ("none",),
    "simple": ("enhsp", "enhsp-opt", "enhsp-any"),
    "parallel": ("enhsp", "enhsp-opt", "enhsp-any"),
    "optimal": ("cp-sat",),
}


def solve(
    approach: str,
    instance: Instance,
    *,
    engine: str | None = None,
    time_limit_s: float = 60.0,
    seed: Schedule | None = None,
) -> Schedule:
    """Solve ``instance`` with ``approach``; the result is not yet checked (see core.schedule)."""
    if approach not in APPROACHES:
        raise ValueError(f"unknown approach {approach!r}; choose one of {', '.join(APPROACHES)}")
    engine = engine or ENGINES[approach][0]
    if engine not in ENGINES[approach]:
        raise ValueError(f"approach {approach} runs with {', '.join(ENGINES[approach])}, not {engine!r}")
    module = importlib.import_module(APPROACHES[approach], __package__)
    return module.solve(instance, approach=approach, engine=engine, time_limit_s=time_limit_s, seed=seed)
