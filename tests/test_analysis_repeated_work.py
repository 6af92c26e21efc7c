"""Work the analysis must do once: each gripper footprint's drop geometry (the bend check and the pose
read the same one), and the tool's refinement for the clash check (once per tool content in a process).
Outputs unchanged: the drops still bend to the cylinder's radius, the refined points are trimesh's."""

from __future__ import annotations

from pathlib import Path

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


def _grid_plate(x0: float, x1: float, y0: float, y1: float, z: float, step: float):
    xs, ys = np.arange(x0, x1 + 1, step), np.arange(y0, y1 + 1, step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    v = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])
    idx = np.arange(gx.size).reshape(gx.shape)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def test_tool_clashes_refine_only_faces_near_a_zone(monkeypatch):
    """A plate 500 mm up (below the table's 900 mm top and the bases' 1000 mm) in 1000 mm squares, with a
    second one 2 m up and 20 m on. The lines are those of the whole refined tool; only the low plate's
    faces near a zone are refined. By hand: 1000 mm faces split five times, a 31.25 mm grid from x = -4000,
    so the points inside the table (x -3400..0, open) run from -4000 + 20 * 31.25 = -3375 to -31.25;
    the unrefined vertices would say -3000..-1000."""
    cell = load_cell(Path(__file__).resolve().parents[1] / "samples" / "semicylinder" / "cell.json")
    low_v, low_f = _grid_plate(-4000.0, 6000.0, -3000.0, 3000.0, 500.0, 1000.0)
    high_v, high_f = _grid_plate(20000.0, 30000.0, -3000.0, 3000.0, 2000.0, 1000.0)
    v, f = np.vstack([low_v, high_v]), np.vstack([low_f, high_f + len(low_v)])
    want = feasibility.clashes("the tool", feasibility.refine(v, f), cell)
    refined: list[int] = []
    whole = feasibility.refine

    def counted(vertices, faces, edge_mm=feasibility.SAMPLE_EDGE_MM):
        refined.append(len(faces))
        return whole(vertices, faces, edge_mm)

    monkeypatch.setattr(feasibility, "refine", counted)
    got = feasibility.tool_clashes("the tool", v, f, cell)
    assert got == want
    assert "the tool intersects the table (top 900 mm) at x -3375..-31 mm" in got
    assert sum(c.startswith("the tool stands in R") for c in got) == 2  # the plate runs under both rails
    assert feasibility.clashes("the tool", v, cell) != want  # the refinement matters here
    # refined: the squares whose box meets a zone's box (closed), two faces each: the table's (x -3400..0,
    # y -1000..1000) 5 columns x 4 rows, each rail's (x -2300..4300, 600 mm about y -+2200) 8 x 2, less
    # the 4 + 4 they share: 44 squares; none of the high plate, none past x = 5000
    assert refined == [88]
