"""Bad values in the simulation's new plybook and cell fields: one line naming the file, exit 2, no output."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from sim_plans import make_plan

DATA = Path(__file__).resolve().parent / "data" / "addon_three_plies"


def _copy(tmp_path: Path) -> tuple[Path, dict, dict]:
    folder = tmp_path / "book"
    shutil.copytree(DATA, folder)
    return (
        folder,
        json.loads((folder / "plybook.json").read_text()),
        json.loads((folder / "cell.json").read_text()),
    )


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "plyteam.core", *args], capture_output=True, text=True, timeout=300
    )


def _one_line_exit_2(r: subprocess.CompletedProcess, *words: str) -> None:
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert all(w in lines[0] for w in words), lines[0]


@pytest.mark.slow
@pytest.mark.parametrize(
    "field, value, words",
    [
        ("bending_length_mm", -40, ("plybook.json", "bending_length_mm")),
        ("flexural_rigidity_Nm", 0, ("plybook.json", "flexural_rigidity_Nm")),
        ("shear", 1.5, ("plybook.json", "shear")),
        ("class", "felt", ("plybook.json", "class")),
    ],
)
def test_bad_material_fields_are_refused_where_they_enter(tmp_path, field, value, words):
    folder, book, _ = _copy(tmp_path)
    book["materials"]["UD T700/M21 prepreg"][field] = value
    (folder / "plybook.json").write_text(json.dumps(book))
    r = _run("analyze", str(folder / "plybook.json"), "--out", str(tmp_path / "a.json"))
    _one_line_exit_2(r, *words)
    assert not (tmp_path / "a.json").exists()


@pytest.mark.slow
@pytest.mark.parametrize(
    "limit", ["placement_tolerance_mm", "max_sag_mm", "breakaway_stretch", "inside_tool_mm"]
)
def test_a_zero_acceptance_limit_in_the_cell_is_refused(tmp_path, limit):
    folder, _, cell = _copy(tmp_path)
    cell["checks"] = {limit: 0}
    (folder / "cell.json").write_text(json.dumps(cell))
    r = _run("analyze", str(folder / "plybook.json"), "--out", str(tmp_path / "a.json"))
    _one_line_exit_2(r, "cell.json", limit)
    assert not (tmp_path / "a.json").exists()


@pytest.mark.bpy
def test_a_material_without_class_cannot_be_simulated(tmp_path):
    folder, book, _ = _copy(tmp_path)
    del book["materials"]["UD T700/M21 prepreg"]["class"]
    (folder / "plybook.json").write_text(json.dumps(book))
    make_plan(tmp_path / "plan.json", ["C1"], ["R1"], plybook=folder / "plybook.json")
    r = _run("simulate", str(tmp_path / "plan.json"), "--report", str(tmp_path / "sim.json"), "--few-plies")
    _one_line_exit_2(r, "plybook.json", "C1", "class")
    assert not (tmp_path / "sim.json").exists()
