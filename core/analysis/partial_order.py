"""The partial order of plies (the dependency matrix read as a DAG): one implementation of each helper.

Planners, bounds and the dependency analysis all need a topological order, the transitive
predecessors and the stacking depth; written once here so that they cannot disagree.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable, Sequence

from ..base.errors import PlanningError

Preds = Callable[[str], Iterable[str]]


def topological_order(nodes: Sequence[str], preds: Preds, what: str = "the plybook") -> list[str]:
    """``nodes`` in their own order, except that a node never comes before one of its predecessors.

    Stable: of the nodes whose predecessors are all placed, the first in ``nodes`` goes next (a plybook
    normally lists plies in lay-up order already). A cycle cannot be scheduled: PlanningError naming it.
    """
    rank = {p: i for i, p in enumerate(nodes)}
    waiting = {p: len(set(preds(p))) for p in nodes}
    succ: dict[str, list[str]] = {p: [] for p in nodes}
    for p in nodes:
        for q in set(preds(p)):
            succ[q].append(p)
    ready = [rank[p] for p in nodes if waiting[p] == 0]
    heapq.heapify(ready)
    order: list[str] = []
    while ready:
        p = nodes[heapq.heappop(ready)]
        order.append(p)
        for s in succ[p]:
            waiting[s] -= 1
            if waiting[s] == 0:
                heapq.heappush(ready, rank[s])
    if len(order) < len(nodes):
        cycle = [p for p in nodes if waiting[p] > 0]
        raise PlanningError(
            f"{what}: the dependency matrix has a cycle among plies "
            f"{', '.join(cycle[:6])}{' ...' if len(cycle) > 6 else ''}"
        )
    return order


def ancestors(nodes: Sequence[str], preds: Preds) -> dict[str, frozenset[str]]:
    """Every node a node (transitively) depends on."""
    out: dict[str, frozenset[str]] = {}
    for p in topological_order(nodes, preds):  # predecessors first, so their sets are complete
        direct = set(preds(p))
        out[p] = frozenset(direct.union(*(out[q] for q in direct)))
    return out


def levels(nodes: Sequence[str], preds: Preds) -> dict[str, int]:
    """Stacking level: 0 for a node without predecessors, else 1 + the highest level below it."""
    lev: dict[str, int] = {}
    for p in topological_order(nodes, preds):
        lev[p] = 1 + max((lev[q] for q in preds(p)), default=-1)
    return lev


def ordered(a: str, b: str, anc: dict[str, frozenset[str]]) -> bool:
    """Whether the partial order fixes which of ``a`` and ``b`` comes first."""
    return a in anc[b] or b in anc[a]
