"""Reach refusals with their distance and the cell change that fixes them, and ``--suggest-cell``.

Default cell (rails at y = -+2200, shoulders 1000 mm up, reach 2900 mm, axis origin x = -2000). A
400 x 400 ply on the crown at developed x 3500..3900 (draped: centre (3700, 0, 1800), far corners
(3900, -+198.7, 1780.1) for s = -+200 on R 1000).

Rail end, the cell's R1 alone (R2 removed): R1's shoulder reaches the far corner (3900, +198.7, 1780.1)
from positions within sqrt(2900² - (2200 + 198.7)² - 780.1²) = 1431.0 mm of x = 3900, so its carriage
must get to 3900 + 2000 - 1431.0 = 4469.0 (the drop itself, the centre, needs only 5700 - 1711.7 =
3988.3). A rail ending 500 mm short of that (max_mm 3969) has no option for the ply; the suggestion
lengthens the rail to >= 4469.

Pick position: with both carriages picking at table_axis_mm 4000 (shoulder x 2000) the grip at the
table centre (-1700, 0, 900) is sqrt(3700² + 2200² + 100²) = 4305.8 mm away, 1405.8 mm short; within
reach from positions up to 300 + sqrt(2900² - 2200² - 100²) = 2186.8, so table_axis_mm 2185 fixes it.
"""

from __future__ import annotations

import json
import math

import pytest
from analysis_helpers import rect_ply, write_book
from plyteam.core.analysis.analyze import FeasibilityError, analyze
from plyteam.core.cli.main import main
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook
from plyteam.core.synthetic.books import cell_document

NEED_MAX = (
    3900 + 2000 - math.sqrt(2900**2 - (2200 + 1000 * math.sin(0.2)) ** 2 - (1000 * math.cos(0.2) - 200) ** 2)
)


def _book(tmp_path, cell: dict):
    return write_book(tmp_path / "b", [rect_ply("E", 1, 3500, -200, 400, 400)], cell=cell)


def test_hand_numbers():
    assert pytest.approx(4469.0, abs=0.5) == NEED_MAX


def test_short_rail_suggestion_gives_the_option_back(tmp_path, capsys):
    cell = cell_document(needle=False)
    cell["robots"] = cell["robots"][:1]
    cell["robots"][0]["axis"]["max_mm"] = NEED_MAX - 500.0
    path = _book(tmp_path, cell)
    book = load_plybook(path)
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(book.default_cell))
    (prob,) = err.value.report.plies
    reach = [r for k, r in prob.reasons if k == "reach"]
    assert len(reach) == 1 and "axis.max_mm" in reach[0] and "fixes it" in reach[0]
    drop = [r for _k, r in prob.reasons if "cannot reach the drop" in r]
    assert drop and all("mm short" in r and "fixes it" in r for r in drop)

    out_cell = tmp_path / "fitted.json"
    assert main(["analyze", str(path), "--suggest-cell", "--out-cell", str(out_cell)]) == 0
    text = capsys.readouterr().out
    diff = [ln.split() for ln in text.splitlines() if ln.startswith("  robots[")]
    assert len(diff) == 1, text
    key, old, arrow, new = diff[0]
    assert key == "robots[R1].axis.max_mm:" and arrow == "→"
    assert float(old) == pytest.approx(NEED_MAX - 500.0, abs=0.01)
    assert float(new) - float(old) >= 500.0
    assert float(new) <= NEED_MAX + 3.0  # the smallest change: no more than the margin beyond the need
    fitted = json.loads(out_cell.read_text())
    assert fitted["robots"][0]["axis"]["max_mm"] == float(new)
    assert fitted | {"robots": cell["robots"]} == cell  # nothing else changed
    assert not (tmp_path / "analysis.json").exists()  # suggesting writes no analysis

    a = analyze(book, load_cell(out_cell))
    opts = a.ply("E").gripper_options
    assert [(o.kind, o.robots) for o in opts] == [("single", ("R1",))]


def test_pick_position_refusal_names_distance_and_table_axis(tmp_path):
    cell = cell_document()
    for r in cell["robots"]:
        r["table_axis_mm"] = 4000.0
    path = _book(tmp_path, cell)
    book = load_plybook(path)
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(book.default_cell))
    (prob,) = err.value.report.plies
    r1 = [r for k, r in prob.reasons if k == "snake" and r.startswith("R1 cannot reach the grip points")]
    assert r1 == [
        "R1 cannot reach the grip points on the table (4306 mm > reach 2900 mm, 1406 mm short, from "
        "table_axis_mm 4000; robots[R1].table_axis_mm 4000 → 2185 fixes it)"
    ]
    (fix,) = prob.suggestion()
    assert [(c.label, c.new) for c in fix.changes] == [("robots[R1].table_axis_mm", 2185.0)]


def test_suggest_cell_on_a_fitting_cell_says_so(tmp_path, capsys):
    path = _book(tmp_path, cell_document())
    assert main(["analyze", str(path), "--suggest-cell"]) == 0
    assert "no change" in capsys.readouterr().out


def test_out_cell_needs_suggest_cell(tmp_path, capsys):
    path = _book(tmp_path, cell_document())
    assert main(["analyze", str(path), "--out-cell", str(tmp_path / "c.json")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_span_refusals_suggest_the_smaller_span_change(tmp_path):
    """A 1000 x 400 ply on the crown: rims 1000 - 2 * 20 - 150 = 810 mm apart. Bars spanning at most
    500 mm refuse the pair (fix: span_max_mm 811, 311 mm more), a team minimum of 900 mm the team (fix:
    team_span_min_mm 809, 91 mm less): the suggestion is the team's, and it gives the team back."""
    cell = cell_document()
    cell["team_span_min_mm"] = 900.0
    for r in cell["robots"]:
        r["span_max_mm"] = 500.0
    path = write_book(tmp_path / "b", [rect_ply("A", 1, 500, -200, 1000, 400)], cell=cell)
    book = load_plybook(path)
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(book.default_cell))
    (prob,) = err.value.report.plies
    snake = [r for k, r in prob.reasons if k == "snake"]
    assert "rims 810 mm apart, R1 spans 300..500 mm (robots[R1].span_max_mm 500 → 811 fixes it)" in snake
    assert "rims 810 mm apart, a team needs 900 mm (team_span_min_mm 900 → 809 fixes it)" in snake
    (fix,) = prob.suggestion()
    assert [(c.label, c.new) for c in fix.changes] == [("team_span_min_mm", 809.0)]
    out_cell = tmp_path / "fitted.json"
    assert main(["analyze", str(path), "--suggest-cell", "--out-cell", str(out_cell)]) == 0
    a = analyze(book, load_cell(out_cell))
    assert [o.kind for o in a.ply("A").gripper_options if o.gripper_type == "snake"] == ["team"]


def test_a_table_too_short_grows_away_from_the_tool(tmp_path, capsys):
    """A 3600 x 400 course on a 3400 mm table (x -3400..0, the mould from x = 0): the table grows to
    3601 mm with its +X edge kept at 0 (centre -1700 - 201 / 2 = -1800.5), not under the mould. Analysed
    again, R1's rim grip at u = 95 lies at table x = -1800.5 - 1800 + 95 = -3505.5, from table_axis_mm
    500 (shoulder x -1500) sqrt(2005.5² + 2200² + 100²) = 2978.6 mm away, 79 mm short; reached from
    positions up to -1505.5 + sqrt(2900² - 2200² - 100²) = 381.3: table_axis_mm 380. With both the
    ply has its team."""
    path = write_book(tmp_path / "b", [rect_ply("L", 1, 200, -200, 3600, 400)])
    book = load_plybook(path)
    first, second = tmp_path / "c1.json", tmp_path / "c2.json"
    assert main(["analyze", str(path), "--suggest-cell", "--out-cell", str(first)]) == 0
    c1 = json.loads(first.read_text())
    assert c1["table"]["size_mm"] == [3601.0, 2000.0] and c1["table"]["center_mm"] == [-1800.5, 0.0]
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(first))
    assert err.value.report.cell == ()  # the grown table does not reach under the mould
    reasons = [r for _k, r in err.value.report.plies[0].reasons]
    assert (
        "team R1+R2: R1 cannot reach the grip points on the table (2979 mm > reach 2900 mm, 79 mm short, "
        "from table_axis_mm 500; robots[R1].table_axis_mm 500 → 380 fixes it)" in reasons
    )
    capsys.readouterr()
    assert (
        main(["analyze", str(path), "--cell", str(first), "--suggest-cell", "--out-cell", str(second)]) == 0
    )
    a = analyze(book, load_cell(second))
    assert [o.kind for o in a.ply("L").gripper_options] == ["team"]


def test_merge_keeps_one_change_per_key():
    """Two plies' fixes: the larger rail end (4470 over 3990), the lower axis start (-300 under -100),
    the first pick position (380), the other (420) reported as a conflict."""
    from plyteam.core.analysis.cellfit import CellChange, Fix, Way, apply, merge

    def c(label, path, old, new, way):
        return CellChange(path, label, old, new, way)

    mx = ("robots", 0, "axis", "max_mm")
    mn = ("robots", 0, "axis", "min_mm")
    ta = ("robots", 0, "table_axis_mm")
    fixes = [
        Fix(
            (
                c("robots[R1].axis.max_mm", mx, 3969, 3990, Way.RAISE),
                c("robots[R1].table_axis_mm", ta, 500, 380, Way.SET),
            )
        ),
        Fix(
            (
                c("robots[R1].axis.max_mm", mx, 3969, 4470, Way.RAISE),
                c("robots[R1].axis.min_mm", mn, 0, -100, Way.LOWER),
            )
        ),
        Fix(
            (
                c("robots[R1].axis.min_mm", mn, 0, -300, Way.LOWER),
                c("robots[R1].table_axis_mm", ta, 500, 420, Way.SET),
            )
        ),
    ]
    changes, conflicts = merge(fixes)
    assert {ch.label: ch.new for ch in changes} == {
        "robots[R1].axis.max_mm": 4470,
        "robots[R1].table_axis_mm": 380,
        "robots[R1].axis.min_mm": -300,
    }
    assert conflicts == ["robots[R1].table_axis_mm: another ply needs 420 (kept 380)"]
    doc = {"robots": [{"id": "R1", "table_axis_mm": 500, "axis": {"min_mm": 0, "max_mm": 3969}}]}
    assert apply(doc, changes) == {
        "robots": [{"id": "R1", "table_axis_mm": 380, "axis": {"min_mm": -300, "max_mm": 4470}}]
    }
    assert doc["robots"][0]["axis"]["max_mm"] == 3969  # the original is left as it was
