"""Concave single-gripper plies and the complete feasibility report, worked out by hand.

Snake 600 x 150 mm (length along the enclosing rectangle's long side). On an L, U or C of 500 x 500 mm
with 150 mm arms the best footprint lies along a 500 x 150 bar: 500 * 150 / (600 * 150) = 83.3 % on
the ply, centred 75 mm in from the bar's outer edge.
"""

from __future__ import annotations

import json

import pytest
from analysis_helpers import DRY, rect_ply, write_book
from plyteam.core.analysis.analyze import FeasibilityError, analyze
from plyteam.core.analysis.grippers import single_placement
from plyteam.core.cli.main import main
from plyteam.core.geometry.measures import enclosing_rect
from plyteam.core.inputs.cell import load_cell, parse_cell
from plyteam.core.inputs.plybook import load_plybook
from plyteam.core.synthetic.books import cell_document
from shapely.geometry import Polygon

L_SHAPE = [[0, 0], [500, 0], [500, 150], [150, 150], [150, 500], [0, 500]]
U_SHAPE = [[0, 0], [500, 0], [500, 500], [350, 500], [350, 150], [150, 150], [150, 500], [0, 500]]
C_SHAPE = [[0, 0], [500, 0], [500, 150], [150, 150], [150, 350], [500, 350], [500, 500], [0, 500]]
SNAKE = parse_cell(cell_document(), "cell").gripper_types["snake"]


@pytest.mark.parametrize(("outline", "vs"), [(L_SHAPE, (75,)), (U_SHAPE, (75,)), (C_SHAPE, (75, 425))])
def test_concave_single_gripper_ply_lies_on_a_bar(outline, vs):
    poly = Polygon(outline)
    p = single_placement(poly, enclosing_rect(poly), SNAKE)
    assert p.coverage == pytest.approx(500 * 150 / (600 * 150), abs=0.005)
    assert min(abs(p.center[1] - v) for v in vs) < 2.0
    assert 200 - 2 <= p.center[0] <= 300 + 2  # the 600 mm footprint spans the whole 500 mm bar


def test_square_with_a_hole():
    """400 x 400 with a 200 x 200 hole: the 150 mm wide footprint at v = 75 covers the 100 mm band
    (400 wide) and 50 mm of the two 100 mm side strips: (40000 + 10000) / 90000."""
    poly = Polygon(
        [[0, 0], [400, 0], [400, 400], [0, 400]], [[[100, 100], [300, 100], [300, 300], [100, 300]]]
    )
    p = single_placement(poly, enclosing_rect(poly), SNAKE)
    assert p.coverage == pytest.approx(50000 / 90000, abs=0.005)
    assert min(abs(p.center[1] - 75), abs(p.center[1] - 325)) < 2.0
    assert p.center[0] == pytest.approx(200, abs=2.0)


def test_l_shaped_ply_analyses_without_a_crash(tmp_path):
    ply = rect_ply("L", 1, 1000, -250, 500, 500) | {"outline": L_SHAPE}
    book = load_plybook(write_book(tmp_path / "b", [ply]))
    a = analyze(book, load_cell(book.default_cell))
    opts = a.ply("L").gripper_options
    assert [(o.kind, o.robots) for o in opts] == [
        ("single", ("R1",)),
        ("single", ("R2",)),
        ("single", ("R2",)),
    ]
    assert opts[0].grips[0]["uv_mm"][1] == pytest.approx(75, abs=2)


def _bad_book(tmp_path):
    sphere = rect_ply("S", 2, 0, 0, 500, 500)
    sphere["mapping"] = {
        "type": "sphere",
        "center_mm": [1000, 0, 300],
        "radius_mm": 1500,
        "p_mm": -250,
        "q_mm": -250,
    }
    plies = [
        rect_ply("OK", 1, 500, -200, 400, 400),
        sphere,
        rect_ply("W", 3, 2000, -200, 1000, 400, material=DRY),
    ]  # dry, two grippers: only one needle
    return write_book(tmp_path / "b", plies)


def test_every_ply_reported_with_each_carried_type(tmp_path):
    path = _bad_book(tmp_path)
    book = load_plybook(path)
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(book.default_cell))
    rep = err.value.report
    assert [p.ply_id for p in rep.plies] == ["S", "W"]
    s, w = (dict(p.reasons) for p in rep.plies)
    assert set(s) == {"snake", "needle"}  # conformal is in the library, but no robot carries one
    assert s["needle"] == "rated single-curved, ply is double-curved"
    assert set(dict(rep.plies[1].reasons)) == {"snake", "needle"}
    assert w["snake"] == "vacuum gripper on air-permeable material"
    needle_w = [r for k, r in rep.plies[1].reasons if k == "needle"]
    assert any("R2 carries one needle" in r for r in needle_w) and any(
        "only R2 carries" in r for r in needle_w
    )
    assert str(err.value) == "2 of 3 plies have no gripper option (S, W)"


def test_cli_table_exit_2_and_keep_going(tmp_path, capsys):
    path = _bad_book(tmp_path)
    out = tmp_path / "a.json"
    assert main(["analyze", str(path), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    assert cap.err.count("\n") == 1 and "2 of 3 plies have no gripper option (S, W)" in cap.err
    rows = [r.split() for r in cap.out.splitlines()]
    k = next(i for i, r in enumerate(rows) if r[:1] == ["S"])
    assert "snake" in rows[k] and rows[k + 1][0] == "needle"  # S: one row per carried type
    assert rows[k + 2][0] == "W" and rows[k + 3][0] == "needle" and "carries" in rows[k + 3]
    assert not out.exists()
    assert main(["analyze", str(path), "--out", str(out), "--keep-going"]) == 0
    doc = json.loads(out.read_text())
    assert [p["id"] for p in doc["plies"]] == ["OK"]
    assert [p["id"] for p in doc["infeasible"]] == ["S", "W"]


def test_cell_clashes_and_reach_reported_together(tmp_path):
    """R1's rail moved to y = -900 runs under the mould's -Y rim (y = -1000, z = 800 < its 1000 mm
    base, 300 mm base radius); the table moved to x = 0 holds the mould's end below its top."""
    cell = cell_document()
    cell["robots"][0]["axis"]["origin_mm"][1] = -900.0
    cell["table"]["center_mm"] = [0.0, 0.0]
    path = write_book(tmp_path / "b", [rect_ply("A", 1, 500, -200, 400, 400)], cell=cell)
    book = load_plybook(path)
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(book.default_cell), keep_going=True)  # clashes are never skipped
    clashes = err.value.report.cell
    assert any(c.startswith("the tool stands in R1's base path") for c in clashes)
    assert any(c.startswith("the tool intersects the table") for c in clashes)
    assert any(c.startswith("the table stands in R1's base path") for c in clashes)


def test_ply_beyond_every_robots_reach(tmp_path):
    """Reach cut to 2000 mm: the crown (y = 0, z = 1800) is sqrt(2200^2 + 800^2) - 2000 = 341 mm beyond
    both shoulders (rails at y = -+2200, shoulders 1000 mm up), the ply's farthest point."""
    cell = cell_document()
    for r in cell["robots"]:
        r["reach_mm"] = 2000.0
    path = write_book(tmp_path / "b", [rect_ply("A", 1, 500, -200, 400, 400)], cell=cell)
    book = load_plybook(path)
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(book.default_cell))
    reach = [r for k, r in err.value.report.plies[0].reasons if k == "reach"]
    gap = float(reach[0].split()[2])
    assert gap == pytest.approx((2200**2 + 800**2) ** 0.5 - 2000, abs=3.0)


def test_smallest_ply_of_the_cell(tmp_path):
    """docs/cell.md: the snake (600 x 150, 40 %) needs 36 000 mm2 under it: a 240 x 150 strip along it
    has options, a 190 mm square (190 * 150 / 90 000 = 32 %; needle 190^2 / 80 000 = 45 % < 50 %) none."""
    strip = rect_ply("ST", 1, 600, -75, 240, 150)
    square = rect_ply("SQ", 2, 1500, -95, 190, 190)
    book = load_plybook(write_book(tmp_path / "b", [strip, square]))
    a = analyze(book, load_cell(book.default_cell), keep_going=True)
    assert [o.gripper_type for o in a.ply("ST").gripper_options] == ["snake", "snake"]
    (sq,) = a.feasibility.plies
    assert sq.ply_id == "SQ"
    assert dict(sq.reasons) == {
        "snake": "only 32% of the gripper on the ply (needs 40%)",
        "needle": "only 45% of the gripper on the ply (needs 50%)",
    }


def test_long_ply_held_by_four_grippers_when_the_cell_allows(tmp_path):
    """3000 x 400 on the crown (developed x 400..3400), cell with "max_grippers_per_ply": 4: snakes at
    the rims and at the thirds between them, t = 1500 - 20 - 75 = 1405 mm from the centre: drops at
    x = 1900 -+ 1405 and 1900 -+ 468.3 on the crown (z = 1800), spaced 936.7 mm (within 300..1500);
    R1 holds the -X pair (tie in reach on the crown), its carriage abreast of their middle at
    x = 963.3 (axis 2963.3), R2's at x = 2836.7 (axis 4836.7). Every planner must schedule it."""
    import dataclasses

    from plyteam.core.analysis.durations import build_instance
    from plyteam.core.checks.schedule_check import check_schedule
    from plyteam.core.planning import solve

    cell = cell_document() | {"max_grippers_per_ply": 4}
    book = load_plybook(write_book(tmp_path / "b", [rect_ply("T", 1, 400, -200, 3000, 400)], cell=cell))
    a = analyze(book, load_cell(book.default_cell))
    opts = a.ply("T").gripper_options
    assert [o.kind for o in opts] == ["team", "team_pairs"]
    four = opts[1]
    assert four.grippers == ("R1.G1", "R1.G2", "R2.G1", "R2.G2") and four.span_mm == pytest.approx(2810 / 3)
    xs = [d["position_mm"][0] for d in four.drops]
    assert xs == pytest.approx([495, 1900 - 1405 / 3, 1900 + 1405 / 3, 3305], abs=0.5)
    assert all(d["position_mm"][2] == pytest.approx(1800, abs=0.5) for d in four.drops)
    assert four.axis_mm == pytest.approx((2000 + (495 + 1431.67) / 2, 2000 + (2368.33 + 3305) / 2), abs=0.5)
    inst = build_instance(a)
    only_four = inst.options[0][1:]  # the planners must cope with the four-gripper option alone, too
    inst4 = dataclasses.replace(inst, options=(only_four,))
    for approach in ("traditional", "optimal"):
        sched = solve(approach, inst4)
        assert check_schedule(inst4, sched) == []
        assert {act.option for act in sched.actions if act.ply == "T"} == {1}
