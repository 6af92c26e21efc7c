"""The simulation's job graph on a hand-made 4-ply book: which bake waits for which, worked out by hand.

Frames (first..last of the cloth, contact, release), and which draped plies can touch:

    A  10..30  contact 22  release 25      A touches B and C
    B  20..45  contact 38  release 50      B touches A and C
    C  28..50  contact 44  release 46      C touches A, B and D
    D  48..70  contact 62  release 65      D touches C only

B waits for A (A released at 25 <= B's contact 38); C waits for A (25 <= 44) but not for B: B and C
are on the tool at the same time (B released at 50 after C's contact 44, C at 46 after B's 38), so in
the monolithic bake neither is a collider of the other; D waits for C (46 <= 62), not for B or A,
which it cannot touch.
"""

from __future__ import annotations

import numpy as np
import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.model.sim_jobs import (
    JobKind,
    PlyWindow,
    close_pairs,
    critical_path,
    job_graph,
    simulated_makespan,
)

WINDOWS = [
    PlyWindow("A", 10, 30, 22, 25),
    PlyWindow("B", 20, 45, 38, 50),
    PlyWindow("C", 28, 50, 44, 46),
    PlyWindow("D", 48, 70, 62, 65),
]
TOUCHES = [{"A", "B"}, {"A", "C"}, {"B", "C"}, {"C", "D"}]
DURATIONS = {"bake:A": 10.0, "bake:B": 30.0, "bake:C": 5.0, "bake:D": 8.0, "checks": 1.0}


def test_each_bake_waits_for_the_plies_under_it():
    g = job_graph(WINDOWS, TOUCHES, (1, 70))
    assert {p: set(g.bake_deps(p)) for p in "ABCD"} == {"A": set(), "B": {"A"}, "C": {"A"}, "D": {"C"}}
    assert set(g.job("checks").deps) == {"bake:A", "bake:B", "bake:C", "bake:D"}
    assert g.job("bake:C").frames == (28, 50)
    order = [j.id for j in g.jobs]
    for j in g.jobs:  # topological: every dependency comes first
        assert all(order.index(d) < order.index(j.id) for d in j.deps)


def test_render_ranges_wait_for_the_plies_they_show():
    g = job_graph(WINDOWS, TOUCHES, (1, 70), render_parts=2)
    renders = g.of_kind(JobKind.RENDER)
    assert [r.frames for r in renders] == [(1, 35), (36, 70)]
    # frames 1..35: D's cloth starts at 48, it still lies flat on the table as built
    assert set(renders[0].deps) == {"bake:A", "bake:B", "bake:C"}
    assert set(renders[1].deps) == {"bake:A", "bake:B", "bake:C", "bake:D"}


def test_critical_path_and_schedules():
    g = job_graph(WINDOWS, TOUCHES, (1, 70))
    path = critical_path(g, DURATIONS)
    # chains: A-B-checks 10+30+1 = 41; A-C-D-checks 10+5+8+1 = 24
    assert path.seconds == pytest.approx(41.0)
    assert path.jobs == ("bake:A", "bake:B", "checks")
    assert simulated_makespan(g, DURATIONS, 1) == pytest.approx(54.0)  # the sum
    # 2 workers: A 0-10; C 10-15 and B 10-40; D 15-23; checks 40-41
    assert simulated_makespan(g, DURATIONS, 2) == pytest.approx(41.0)
    with pytest.raises(InputError):
        simulated_makespan(g, DURATIONS, 0)


def test_close_pairs_by_distance_between_draped_plies():
    xy = np.stack(np.meshgrid(np.linspace(0, 0.5, 11), np.linspace(0, 0.5, 11)), -1).reshape(-1, 2)
    sheet = lambda dx, z: np.column_stack([xy[:, 0] + dx, xy[:, 1], np.full(len(xy), z)])  # noqa: E731
    targets = {
        "low": sheet(0.0, 0.0),
        "on_it": sheet(0.2, 0.004),  # 4 mm above, overlapping in plan
        "beside": sheet(0.507, 0.0),  # 7 mm gap at the edge
        "far": sheet(0.0, 0.1),  # 100 mm above "low", 96 above "on_it"
    }
    assert close_pairs(targets) == {
        frozenset(("low", "on_it")),
        frozenset(("low", "beside")),
        frozenset(("on_it", "beside")),
    }


def test_a_failed_bake_is_named_and_the_bakes_over_it_say_which_ply_under_them_failed():
    """A's bake fails: B and C (which wait for A) fail with A's error passed on by Dask, and D (over C)
    with C's; each is named for the ply under it that failed, in the graph's order; A keeps its own."""
    from plyteam.core.base.errors import PlyteamError
    from plyteam.core.cli.commands.simulate_jobs import _bake_failures

    g = job_graph(WINDOWS, TOUCHES, (1, 70))
    own = PlyteamError("bake of ply A failed: exit -9")
    errors = {"bake:D": own, "bake:C": own, "bake:B": own, "bake:A": own}  # the order Dask reports them
    assert _bake_failures(g, errors) == {
        "bake:A": "bake of ply A failed: exit -9",
        "bake:B": "not baked: the bake of ply A under it failed",
        "bake:C": "not baked: the bake of ply A under it failed",
        "bake:D": "not baked: the bake of ply C under it failed",
    }
    # B fails on its own, A is fine: B keeps its message; a non-plyteam error names its type
    assert _bake_failures(g, {"bake:B": ValueError("bad cache")}) == {"bake:B": "ValueError: bad cache"}
