"""Work the analysis must do once: each gripper footprint's drop geometry (the bend check and the pose
read the same one), and the tool's refinement for the clash check (once per tool content in a process).
Outputs unchanged: the drops still bend to the cylinder's radius, the refined points are trimesh's."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_helpers import crown_strip, write_book
from plyteam.core.analysis import feasibility
from plyteam.core.analysis.analyze import analyze
from plyteam.core.geometry.measures import SurfaceMap
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook

RADIUS = 400.0  # the snakes' minimum bend is 350 mm: every option kind is accepted


def test_each_footprint_is_dropped_once(tmp_path, monkeypatch):
    tool = {
        "shape": {
            "type": "half_cylinder",
            "radius_mm": RADIUS,
            "length_mm": 4000.0,
            "origin_mm": [0, 0, 1400.0],
        }
    }
    plies = [
        crown_strip("S", 1, 300, 400, 600, 0.0),
        crown_strip("P", 2, 800, 1000, 400, 0.25),
    ]  # single; pair+team
    book = load_plybook(write_book(tmp_path / "b", plies, tool=tool))
    cell = load_cell(book.default_cell)
    queries: list[bytes] = []
    point = SurfaceMap.point

    def counted(self, q):
        queries.append(np.asarray(q, float).tobytes())
        return point(self, q)

    monkeypatch.setattr(SurfaceMap, "point", counted)
    a = analyze(book, cell)
    kinds = {o.kind for p in a.plies for o in p.gripper_options}
    assert {"single", "pair", "team"} <= {str(k) for k in kinds}
    drops = [d for p in a.plies for o in p.gripper_options for d in o.drops]
    assert len(drops) >= 5  # S: one per robot; P: a pair per robot and a team, two drops each
    for d in drops:  # the circle through a footprint across the arc is the cylinder's section
        assert d["bend_radius_mm"] == pytest.approx(RADIUS, rel=0.03)
    three = [q for q in queries if len(q) == 3 * 2 * 8]  # a footprint's ends and centre
    assert len(three) >= 3  # S's footprint and P's two rims at least
    assert len(three) == len(set(three)), "a footprint's drop geometry was computed twice"


def test_tool_refinement_once_per_tool_content():
    v = np.array([[0, 0, 0], [1000, 0, 0], [1000, 800, 0], [0, 800, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    first = feasibility.refine(v, f)
    import trimesh

    want, _f = trimesh.remesh.subdivide_to_size(v, f, max_edge=feasibility.SAMPLE_EDGE_MM, max_iter=8)
    assert np.array_equal(first, want)
    assert np.linalg.norm(first.max(axis=0) - [1000, 800, 0]) == 0.0
    assert feasibility.refine(v.copy(), f.copy()) is first  # same content: not refined again
    assert not first.flags.writeable  # shared: no caller may change what another reads
    moved = feasibility.refine(v * 2.0, f)
    assert moved is not first and moved.max(axis=0).tolist() == [2000.0, 1600.0, 0.0]
