"""A ply whose target overhangs the tool: the unsupported area, worked out by hand.

Plate tool 1000 x 1000 mm at z = 1000 (x 200..1200, y -500..500). Ply H, 400 x 300 mm laid flat on it
from x = 900: its last 100 mm (x 1200..1300) hang past the plate's edge, 100 x 300 = 30 000 mm², 25 %
of its 120 000 mm². Ply K, 400 x 300 from x = 300, lies on the plate: no overhang.
"""

from __future__ import annotations

import json

import pytest
from analysis_helpers import PREPREG, write_book
from plyteam.core.analysis.analyze import analyze
from plyteam.core.cli.main import main
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook

PLATE_OBJ = """v 200 -500 1000
v 1200 -500 1000
v 1200 500 1000
v 200 500 1000
f 1 2 3
f 1 3 4
"""


def _flat(pid: str, seq: int, x: float, offset: float) -> dict:
    return {
        "id": pid,
        "sequence": seq,
        "material": PREPREG,
        "thickness_mm": 0.25,
        "outline": [[0, 0], [400, 0], [400, 300], [0, 300]],
        "mapping": {"type": "plane", "origin_mm": [0, 0, 1000], "x_mm": x, "y_mm": -150, "offset_mm": offset},
        "mesh_vertices": 300,
    }


@pytest.fixture
def book_path(tmp_path):
    folder = tmp_path / "plate"
    folder.mkdir()
    (folder / "plate.obj").write_text(PLATE_OBJ)
    return write_book(
        folder, [_flat("K", 1, 300, 0.25), _flat("H", 2, 900, 0.25)], tool={"mesh": "plate.obj"}
    )


def test_overhang_area_by_hand(book_path):
    book = load_plybook(book_path)
    a = analyze(book, load_cell(book.default_cell))
    assert a.ply("K").overhang is None
    h = a.ply("H").overhang
    assert h is not None
    assert h.area_mm2 == pytest.approx(30_000.0, rel=0.02)
    assert h.share == pytest.approx(0.25, abs=0.005)
    doc = a.to_json()
    by_id = {p["id"]: p for p in doc["plies"]}
    assert by_id["K"]["overhang"] is None
    assert by_id["H"]["overhang"]["percent_of_ply"] == pytest.approx(25.0, abs=0.5)


def test_overhang_is_a_warning_of_analyze(book_path, tmp_path, capsys):
    out = tmp_path / "a.json"
    assert main(["analyze", str(book_path), "--out", str(out), "--quiet"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "overhangs the tool" in ln]
    assert len(lines) == 1 and lines[0].startswith("warning: ply H: ")
    area = float(lines[0].split()[3])
    assert area == pytest.approx(30_000.0, rel=0.02)
    assert json.loads(out.read_text())["plies"][1]["overhang"]["area_mm2"] == pytest.approx(30_000, rel=0.02)
