"""A real arm's reach is its model's, and ``--suggest-cell`` moves the layout, never ``reach_mm``.

Hand-made case: R1 alone, a KR 210 R2700-2 (a1 330, d1 645, a2 1150, a3 115, d4 1220) with one snake
(its slot is the flange's middle), base top 1000 mm up, facing +y. The 400 x 400 ply on the crown
(drop at the centre (3700, 0, 1800), normal up) is laid with the carriage abreast, so A2 stands at
x 3700, 330 mm in from the rail, z 1000 + 645 = 1645. The wrist centre sits 450 (stack) + 215 (d6)
above a pad facing up; the highest pose of the laying motion is the retreat, 350 mm above the drop:
wrist z 1800 + 350 + 665 = 2815, 1170 mm above A2. The arm reaches its wrist centre up to
a2 + sqrt(d4² + a3²) = 1150 + 1225.41 = 2375.41 mm from A2.

With the rail at y = -(330 + h0), h0 = sqrt(2475.41² - 1170²) = 2181.45, that wrist is 100 mm beyond
the reach. In reach again when A2 is sqrt(2375.41² - 1170²) = 2067.28 mm from it across: the rail
moves 114.17 mm towards the tool (more than 100 because the line to the wrist climbs at 28°).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from analysis_helpers import rect_ply, write_book
from plyteam.core.analysis.analyze import FeasibilityError, analyze
from plyteam.core.base.errors import InputError
from plyteam.core.cli.main import main
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook
from plyteam.core.synthetic.books import cell_document

REACH_W = 1150 + math.hypot(1220, 115)
ABOVE_A2 = 1800 + 350 + 450 + 215 - (1000 + 645)
H0 = math.sqrt((REACH_W + 100) ** 2 - ABOVE_A2**2)
NEED = H0 - math.sqrt(REACH_W**2 - ABOVE_A2**2)
RAIL_Y = -(330 + H0)


def _cell(rail_y: float = RAIL_Y, **robot) -> dict:
    cell = cell_document(needle=False)
    cell["robots"] = cell["robots"][:1]
    r = cell["robots"][0]
    r["model"] = "KR 210 R2700-2"
    del r["reach_mm"]
    r["grippers"] = r["grippers"][:1]
    r["axis"]["origin_mm"][1] = rail_y
    r.update(robot)
    return cell


def _book(tmp_path, cell: dict):
    return write_book(tmp_path / "b", [rect_ply("E", 1, 3500, -200, 400, 400)], cell=cell)


def test_hand_numbers():
    assert pytest.approx(2375.41, abs=0.01) == REACH_W
    assert ABOVE_A2 == 1170
    assert pytest.approx(2181.45, abs=0.01) == H0
    assert pytest.approx(114.17, abs=0.01) == NEED


def test_the_ik_refuses_the_retreat_100_mm_beyond_and_accepts_the_hand_worked_rail(tmp_path):
    book = load_plybook(_book(tmp_path / "far", _cell()))
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(book.default_cell))
    (prob,) = err.value.report.plies
    assert any("wrist centre would be" in r and "(the arm reaches 2375 mm)" in r for _k, r in prob.reasons)
    assert not any("reach_mm" in r for _k, r in prob.reasons)  # no sphere of reach_mm ran first
    near = load_plybook(_book(tmp_path / "near", _cell(RAIL_Y + NEED + 1.0)))  # the hand figure, +1 mm
    assert [o.kind for o in analyze(near, load_cell(near.default_cell)).ply("E").gripper_options] == [
        "single"
    ]
    short = load_plybook(_book(tmp_path / "short", _cell(RAIL_Y + NEED - 1.0)))  # and 1 mm short of it
    with pytest.raises(FeasibilityError, match="retreat pose"):
        analyze(short, load_cell(short.default_cell))


def test_suggest_cell_moves_the_rail_by_the_hand_worked_distance(tmp_path, capsys):
    cell = _cell()
    path = _book(tmp_path, cell)
    out_cell = tmp_path / "fitted.json"
    assert main(["analyze", str(path), "--suggest-cell", "--out-cell", str(out_cell)]) == 0
    text = capsys.readouterr().out
    assert "reach_mm" not in text
    assert "the suggested cell analyses clean (round 1)" in text
    diff = [ln.split() for ln in text.splitlines() if ln.startswith("  robots[") or ln.startswith("  table")]
    assert len(diff) == 1, text
    key, old, arrow, new = diff[0]
    assert key == "robots[R1].axis.origin_mm[1]:" and arrow == "→"
    assert float(old) == pytest.approx(RAIL_Y, abs=0.01)
    assert NEED <= float(new) - float(old) <= NEED + 3.0  # towards the tool, by the hand figure
    fitted = json.loads(out_cell.read_text())
    x, y, z = fitted["robots"][0]["axis"]["origin_mm"]
    assert (x, z) == (-2000.0, 0.0) and y == pytest.approx(float(new), abs=0.01)  # printed to 6 digits
    book = load_plybook(path)
    opts = analyze(book, load_cell(out_cell)).ply("E").gripper_options
    assert [(o.kind, o.robots) for o in opts] == [("single", ("R1",))]


def test_reach_mm_of_a_model_robot_is_the_models(tmp_path, capsys):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(_cell()))
    assert load_cell(path).robots[0].reach_mm == 330 + 1150 + 1220  # the type name's 2700
    path.write_text(json.dumps(_cell(reach_mm=2700.0)))
    assert load_cell(path).robots[0].reach_mm == 2700
    path.write_text(json.dumps(_cell(reach_mm=2900.0)))
    with pytest.raises(InputError) as err:
        load_cell(path)
    msg = str(err.value)
    assert "robot R1" in msg and "'reach_mm' 2900" in msg and "KR 210 R2700-2" in msg and "2700 mm" in msg
    book = _book(tmp_path / "cli", _cell(reach_mm=2900.0))
    assert main(["analyze", str(book), "--out", str(tmp_path / "a.json")]) == 2
    err_text = capsys.readouterr().err
    assert err_text.count("\n") == 1 and "contradicts its model" in err_text
    assert not (tmp_path / "a.json").exists()


@pytest.mark.slow
def test_suggest_cell_takes_the_way_out_that_fits_every_ply_not_each_plys_smallest(tmp_path, capsys):
    """The sample on its cell with real KR 210 arms: P01 and P18 (3200 mm long) have no option. Each
    one's smallest change moves R1's rail 331 mm towards the table for a team grip, which costs other
    plies theirs; the rims option of one robot needs its bar to spread to the rims' distance instead:
    3200 - 2 x 20 (edge margin) - 150 (pad width) = 3010 mm, +1 mm margin. That one change fits all 23."""
    sample = Path(__file__).resolve().parents[1] / "samples" / "semicylinder" / "plybook.json"
    cell_path = Path(__file__).resolve().parent / "data" / "kr210_cell" / "cell.json"
    book = load_plybook(sample)
    with pytest.raises(FeasibilityError) as err:
        analyze(book, load_cell(cell_path))
    assert sorted(p.ply_id for p in err.value.report.plies) == ["P01", "P18"]
    (smallest,) = {f.changes for p in err.value.report.plies for f in p.suggestion()}
    assert [(c.label, c.new) for c in smallest] == [("robots[R1].axis.origin_mm[1]", -1869.0)]
    moved = json.loads(cell_path.read_text())
    moved["robots"][0]["axis"]["origin_mm"][1] = -1869.0
    (tmp_path / "moved.json").write_text(json.dumps(moved))
    with pytest.raises(FeasibilityError) as err:  # the plies' smallest change alone does not fit the book
        analyze(book, load_cell(tmp_path / "moved.json"))
    out_cell = tmp_path / "fitted.json"
    args = ["analyze", str(sample), "--cell", str(cell_path), "--suggest-cell", "--out-cell", str(out_cell)]
    assert main([*args, "--allow-path", str(cell_path.parent)]) == 0
    text = capsys.readouterr().out
    assert "the suggested cell analyses clean (round 1)" in text
    diff = [ln.strip() for ln in text.splitlines() if ln.startswith(("  robots[", "  table"))]
    assert diff == ["robots[R1].span_max_mm: 1500 → 3011"], text
    assert len(analyze(book, load_cell(out_cell)).plies) == 23
