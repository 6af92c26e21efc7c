"""Strict documents: a key no reader knows is refused where the document enters, with the nearest known
key named (a misspelling used to keep the default silently); ids are checked where the cell enters.

Each expected suggestion is the key a person meant, written out by hand; each refusal is one line,
exit 2, naming the file and the place in it.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
from analysis_helpers import PREPREG, rect_ply, write_book
from plyteam.core.base import validation
from plyteam.core.base.errors import InputError
from plyteam.core.cli.main import main
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook
from plyteam.core.synthetic.books import cell_document

REPO = Path(__file__).resolve().parents[1]


def _gtype(c: dict) -> dict:
    return c["gripper_types"]["snake"]


def _rename(d: dict, old: str, new: str) -> None:
    d[new] = d.pop(old)


#: (what is misspelled, how, the file's place named, the key suggested)
CELL_CASES = {
    "MIN_BEND_RADIUS_MM": (
        lambda c: _rename(_gtype(c), "min_bend_radius_mm", "MIN_BEND_RADIUS_MM"),
        "gripper type snake",
        "min_bend_radius_mm",
    ),
    "axes_may_cros": (lambda c: c.update(axes_may_cros=False), "cell ", "axes_may_cross"),
    "team_span_min_m": (
        lambda c: _rename(c, "team_span_min_mm", "team_span_min_m"),
        "cell ",
        "team_span_min_mm",
    ),
    "FORMAT": (lambda c: _rename(c, "format", "FORMAT"), "cell ", "format"),
    "robot reach": (lambda c: _rename(c["robots"][0], "reach_mm", "reach"), "robot R1", "reach_mm"),
    "axis speed": (
        lambda c: _rename(c["robots"][1]["axis"], "speed_mm_s", "speed_mms"),
        "robot R2 axis",
        "speed_mm_s",
    ),
    "gripper typ": (lambda c: _rename(c["robots"][0]["grippers"][0], "type", "typ"), "gripper R1.G1", "type"),
    "table centre": (lambda c: _rename(c["table"], "center_mm", "centre_mm"), "table", "center_mm"),
    "timing vacum": (lambda c: _rename(c["timing"], "vacuum_s", "vacum_s"), "timing", "vacuum_s"),
    "checks sag": (lambda c: c.update(checks={"max_sag": 100.0}), "checks", "max_sag_mm"),
}


@pytest.mark.parametrize("case", list(CELL_CASES))
def test_misspelled_cell_key_is_refused_with_the_nearest_key(tmp_path, case):
    mutate, place, suggestion = CELL_CASES[case]
    cell = cell_document(4000.0)
    mutate(cell)
    path = tmp_path / "cell.json"
    path.write_text(json.dumps(cell))
    with pytest.raises(InputError) as exc:
        load_cell(path)
    msg = str(exc.value)
    assert str(path) in msg and place in msg, msg
    assert f"did you mean '{suggestion}'?" in msg, msg
    assert "\n" not in msg


def test_free_text_keys_stay_allowed(tmp_path):
    cell = cell_document(4000.0)
    cell["comment"] = "free text"
    cell["robots"][0]["description"] = "the left one"
    path = tmp_path / "cell.json"
    path.write_text(json.dumps(cell))
    assert load_cell(path).robots[0].id == "R1"


def _book(tmp_path: Path, **extra) -> tuple[Path, dict]:
    path = write_book(tmp_path, [rect_ply("A", 1, 500, -200, 700, 300, n=60)], **extra)
    return path, json.loads(path.read_text())


BOOK_CASES = {
    "top stackng": (lambda b: b.update(stackng="offset"), "plybook ", "stacking"),
    "tool meshh": (lambda b: b["tool"].update(meshh="tool.obj"), "tool", "mesh"),
    "shape radius": (lambda b: _rename(b["tool"]["shape"], "radius_mm", "radius"), "tool shape", "radius_mm"),
    "ply thickness": (lambda b: _rename(b["plies"][0], "thickness_mm", "thickness"), "ply A", "thickness_mm"),
    "mapping arc": (lambda b: _rename(b["plies"][0]["mapping"], "arc_mm", "arc"), "ply A: mapping", "arc_mm"),
    "material gsm": (
        lambda b: _rename(b["plies"][0]["material"], "areal_weight_gsm", "areal_weight_gms"),
        "material prepreg",
        "areal_weight_gsm",
    ),
    "material CLASS": (
        lambda b: _rename(b["plies"][0]["material"], "class", "CLASS"),
        "material prepreg",
        "class",
    ),
    "transform up": (lambda b: b.update(transform={"tool_axis": "+X", "upp": "+Z"}), "transform", "up"),
}


@pytest.mark.parametrize("case", list(BOOK_CASES))
def test_misspelled_plybook_key_is_refused_with_the_nearest_key(tmp_path, case):
    mutate, place, suggestion = BOOK_CASES[case]
    path, doc = _book(tmp_path)
    mutate(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as exc:
        load_plybook(path)
    msg = str(exc.value)
    assert str(path) in msg and place in msg, msg
    assert f"did you mean '{suggestion}'?" in msg, msg


def test_misspelled_drape_key_is_refused(tmp_path):
    ply = {
        "id": "D",
        "sequence": 1,
        "material": PREPREG,
        "drape": {
            "seed_mm": [500, 0, 1800],
            "direction": [1, 0, 0],
            "outline": [[0, 0], [300, 0], [300, 200]],
        },
    }
    ply["drape"]["step_m"] = 10
    path = write_book(tmp_path, [ply])
    with pytest.raises(InputError, match=r"ply D: drape: unknown key 'step_m' \(did you mean 'step_mm'\?\)"):
        load_plybook(path)


def test_wrong_type_on_a_material_no_ply_uses_is_refused(tmp_path):
    path, _doc = _book(tmp_path, materials={"spare": {"class": "ud", "areal_weight_gsm": "heavy"}})
    with pytest.raises(InputError, match=r"material spare: 'areal_weight_gsm' must be a number"):
        load_plybook(path)
    path, _doc = _book(tmp_path, materials={"spare": {"clas": "ud"}})
    with pytest.raises(InputError, match=r"material spare: unknown key 'clas' \(did you mean 'class'\?\)"):
        load_plybook(path)


def test_cli_refuses_a_misspelled_key_in_one_line(tmp_path, capsys):
    path, _doc = _book(tmp_path)
    cell = cell_document(4000.0)
    cell["axes_may_cros"] = False
    (tmp_path / "cell.json").write_text(json.dumps(cell))
    out = tmp_path / "out" / "analysis.json"
    assert main(["analyze", str(path), "--out", str(out), "--quiet"]) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "did you mean 'axes_may_cross'?" in lines[0], lines
    assert not out.exists()


@pytest.mark.parametrize(
    "folder",
    ["semicylinder", "dome", pytest.param("wingskin", marks=pytest.mark.slow)],  # wingskin: a STEP tool, 13 s
    ids=lambda f: f"sample {f} loads unchanged",
)
def test_every_sample_document_passes_the_strict_check(folder):
    book = REPO / "samples" / folder / "plybook.json"
    if not book.exists():
        pytest.skip(f"{book} not in this checkout")
    loaded = load_plybook(book)
    assert loaded.plies and load_cell(loaded.default_cell).robots


def test_nearest_ignores_case_and_names_nothing_far():
    assert validation.nearest("FORMAT", {"format", "units"}) == "format"
    assert validation.nearest("zzz", {"format", "units"}) is None
    with pytest.raises(InputError, match=r"x: unknown key 'zzz' \(known: format, units\)"):
        validation.known_keys({"zzz": 1}, {"format", "units"}, "x")


# -------------------------------------------------------------------------------------------------- ids


def _cell_with(tmp_path: Path, change) -> Path:
    cell = copy.deepcopy(cell_document(4000.0))
    change(cell)
    path = tmp_path / "cell.json"
    path.write_text(json.dumps(cell))
    return path


@pytest.mark.parametrize("name", ["tool", "table", "self", "Table"])
def test_robot_named_like_a_static_object_is_refused(tmp_path, name):
    path = _cell_with(tmp_path, lambda c: c["robots"][1].update(id=name))
    with pytest.raises(InputError, match=rf"robots\[1\]: id '{name}' is reserved"):
        load_cell(path)


def test_gripper_id_used_on_two_robots_is_refused(tmp_path):
    path = _cell_with(tmp_path, lambda c: c["robots"][1]["grippers"][0].update(id="R1.G1"))
    with pytest.raises(InputError, match=r"gripper id 'R1.G1' is on robot R1 and on robot R2"):
        load_cell(path)


@pytest.mark.parametrize("cls", [[0.0, 0.0, 0.0], {"x": 1}, 3, None])
def test_a_material_class_that_is_no_name_is_refused_in_one_line(tmp_path, cls):
    """bench_fuzz found a list or an object as a material's ``class`` raising TypeError (unhashable) where
    the class was looked up: it is refused as any unknown class is, naming the material."""
    ply = rect_ply("A", 1, 500, -200, 700, 300)
    ply["material"] = {**PREPREG, "class": cls}
    path = write_book(tmp_path / "b", [ply])
    with pytest.raises(InputError, match=r"material .*: 'class' must be one of"):
        load_plybook(path)
