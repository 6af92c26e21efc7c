"""`plyteam analyze` end to end: the sample, plots, and every bad input -> one stderr line, exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from analysis_helpers import rect_ply, write_book, write_woven
from plyteam.core.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
SEMI = ROOT / "samples" / "semicylinder" / "plybook.json"


@pytest.mark.slow
def test_analyze_the_sample_with_plots(tmp_path, capsys):
    out = tmp_path / "analysis.json"
    assert main(["analyze", str(SEMI), "--out", str(out), "--plots", str(tmp_path / "plots")]) == 0
    text = capsys.readouterr().out
    assert "P01" in text and "P23" in text and "R1+R2 team" in text
    assert "semicylinder: 23 plies" in text
    doc = json.loads(out.read_text())
    assert len(doc["plies"]) == 23 and doc["dependencies"] and doc["hull"] and doc["immediate"]
    opt = doc["plies"][0]["gripper_options"][0]
    assert set(opt) >= {"robots", "grippers", "grips", "drops"}
    for name in ("flat_patterns.png", "draped.png", "dag.png"):
        png = (tmp_path / "plots" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


@pytest.mark.slow
def test_console_entry_point_and_exit_code(tmp_path):
    """The real process: `python -m plyteam.core analyze` with an explicit --cell."""
    out = tmp_path / "a.json"
    ok = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "analyze",
            str(ROOT / "samples/dome/plybook.json"),
            "--cell",
            str(ROOT / "samples/dome/cell.json"),
            "--out",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert ok.returncode == 0, ok.stderr
    assert json.loads(out.read_text())["name"] == "dome"
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "analyze",
            str(tmp_path / "nope.json"),
            "--out",
            str(tmp_path / "b.json"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr
    assert "nope.json: file not found" in bad.stderr
    assert not (tmp_path / "b.json").exists()


def _book(folder: Path, mutate) -> Path:
    path = write_book(
        folder, [rect_ply("A", 1, 500, -200, 1000, 400), rect_ply("B", 2, 1300, -200, 400, 400)]
    )
    if mutate:
        doc = json.loads(path.read_text())
        mutate(doc, folder)
        path.write_text(json.dumps(doc))
    return path


def _no_uv(doc, folder):
    (folder / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    doc["plies"][1] = {"id": "B", "sequence": 2, "material": {"name": "m"}, "mesh": "flat.obj"}


CASES = {
    "malformed JSON": (
        lambda f: (f.mkdir(), (f / "plybook.json").write_text("{oops"), f / "plybook.json")[-1],
        "malformed JSON at line 1",
    ),
    "missing mesh": (
        lambda f: _book(f, lambda d, _f: d["plies"][1].update(mesh="meshes/B.obj")),
        "ply B: mesh file",
    ),
    "mesh without UVs": (lambda f: _book(f, _no_uv), "ply B: mesh flat.obj has no UV coordinates"),
    "self-intersecting outline": (
        lambda f: _book(
            f, lambda d, _f: d["plies"][0].update(outline=[[0, 0], [400, 400], [400, 0], [0, 400]])
        ),
        "ply A: outline is not a simple polygon",
    ),
    "zero-area outline": (
        lambda f: _book(f, lambda d, _f: d["plies"][0].update(outline=[[0, 0], [400, 0], [800, 0]])),
        "ply A: outline has zero area",
    ),
    "unknown units": (lambda f: _book(f, lambda d, _f: d.update(units="inch")), "unknown units 'inch'"),
    "no gripper fits": (
        lambda f: _book(
            f,
            lambda d, _f: d["plies"][1].update(
                material={"name": "glass mat", "air_permeable": True},
                mapping={"type": "cylinder", "x_mm": 1300, "arc_mm": -1400},
            ),
        ),
        "ply B .*no gripper of the cell can handle it",
    ),
    "cyclic stacking": (write_woven, "cyclic stacking: "),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_one_line_exit_2_no_output(tmp_path, capsys, case):
    make, message = CASES[case]
    path = make(tmp_path / "book")
    out = tmp_path / "out" / "analysis.json"
    out.parent.mkdir()
    assert main(["analyze", str(path), "--out", str(out), "--plots", str(tmp_path / "plots")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("plyteam analyze: error: "), err
    assert "Traceback" not in err
    import re

    assert re.search(message, err), err
    assert list(out.parent.iterdir()) == []  # nothing written, not even a temporary file
    assert not (tmp_path / "plots").exists()
