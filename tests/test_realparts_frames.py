"""The plybook ``transform``: an export in the designer's frame lands exactly where the world one is.

The mould of analysis_helpers (half cylinder R 1000 along +X, axis at z = 800) is written in a frame
whose tool axis is +Y and whose origin lies 800 mm above the axis' start and 300 mm along it:
file = R^T (world - t) with R = rows [+Y, +Z x +Y, +Z] = [[0, 1, 0], [-1, 0, 0], [0, 0, 1]].
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from analysis_helpers import PREPREG, cylinder_point
from plyteam.core.analysis.analyze import analyze
from plyteam.core.base.errors import InputError
from plyteam.core.cli.main import main
from plyteam.core.geometry import meshing, tool
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.frames import parse_transform
from plyteam.core.inputs.plybook import load_plybook
from plyteam.core.synthetic.books import cell_document
from shapely.geometry import Polygon

R = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
T = np.array([300.0, 0.0, 800.0])


def test_axis_names_give_the_rotation_worked_out_by_hand():
    f = parse_transform({"tool_axis": "+Y", "up": "+Z", "translation_mm": list(T)}, "x")
    assert f.rotation == pytest.approx(R)
    assert f.points(np.array([[0.0, 1000.0, 0.0]])) == pytest.approx(np.array([[1300.0, 0.0, 800.0]]))
    g = parse_transform({"tool_axis": "-Z", "up": "+Y"}, "x")  # Y-up export, mould along -Z
    assert g.vectors(np.array([[0, 0, -1.0], [0, 1.0, 0]])) == pytest.approx(
        np.array([[1.0, 0, 0], [0, 0, 1]])
    )
    assert np.linalg.det(g.rotation) == pytest.approx(1.0)


def _write(folder, transform, to_file):
    (folder / "meshes").mkdir(parents=True)
    tv, tf = tool.tool_mesh(
        {"type": "half_cylinder", "radius_mm": 1000, "length_mm": 4000, "origin_mm": [0, 0, 800]}, "t"
    )
    meshing.write_obj(folder / "meshes" / "tool.obj", to_file(tv), tf, np.zeros((len(tv), 2)))
    uv, faces = meshing.triangulate_polygon(Polygon([[0, -200], [1000, -200], [1000, 200], [0, 200]]), 400)
    uv = uv + [500, 0]
    meshing.write_obj(folder / "meshes" / "A.obj", to_file(cylinder_point(uv[:, 0], uv[:, 1])), faces, uv)
    doc = {
        "units": "mm",
        "tool": {"mesh": "meshes/tool.obj"},
        "plies": [{"id": "A", "material": PREPREG, "mesh": "meshes/A.obj"}],
    }
    if transform:
        doc["transform"] = transform
    (folder / "plybook.json").write_text(json.dumps(doc))
    (folder / "cell.json").write_text(json.dumps(cell_document()))
    return folder / "plybook.json"


@pytest.mark.slow
def test_rotated_export_analyses_like_the_world_one(tmp_path):
    world = load_plybook(_write(tmp_path / "w", None, lambda p: p))
    moved = load_plybook(
        _write(
            tmp_path / "f", {"tool_axis": "+Y", "up": "+Z", "translation_mm": list(T)}, lambda p: (p - T) @ R
        )
    )  # R^T (p - t), row-wise
    assert moved.tool.vertices == pytest.approx(world.tool.vertices, abs=1e-3)
    assert moved.plies[0].vertices == pytest.approx(world.plies[0].vertices, abs=1e-3)
    cell = load_cell(tmp_path / "w" / "cell.json")
    a, b = analyze(world, cell).plies[0], analyze(moved, cell).plies[0]
    assert (
        [o.kind for o in a.gripper_options] == [o.kind for o in b.gripper_options] == ["pair", "pair", "team"]
    )
    for oa, ob in zip(a.gripper_options, b.gripper_options, strict=True):
        for da, db in zip(oa.drops, ob.drops, strict=True):
            assert db["position_mm"] == pytest.approx(da["position_mm"], abs=0.01)
            assert db["normal"] == pytest.approx(da["normal"], abs=1e-4)


def test_untransformed_export_clashes_with_the_rail(tmp_path, capsys):
    """Left along +Y (4000 mm long from y = -300), the mould crosses R1's rail at y = -2200: caught."""
    path = _write(tmp_path / "f", None, lambda p: (p - T) @ R)
    assert main(["analyze", str(path), "--out", str(tmp_path / "a.json")]) == 2
    err = capsys.readouterr().err
    assert "the tool stands in R2's base path" in err and err.count("\n") == 1
    assert not (tmp_path / "a.json").exists()


@pytest.mark.parametrize(
    ("transform", "message"),
    [
        ({"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, "must be a proper rotation"),
        ({"rotation": [[1, 0, 0], [0, 2, 0], [0, 0, 1]]}, "must be a proper rotation"),
        ({"tool_axis": "+Y", "up": "-Y"}, "must be different axes"),
        ({"tool_axis": "Y", "up": "+Z"}, "'tool_axis' must be one of"),
        ({"tool_axis": "+Y", "up": "+Z", "scale": 2}, "unknown key"),
    ],
)
def test_bad_transforms(tmp_path, transform, message):
    path = _write(tmp_path / "f", transform, lambda p: p)
    with pytest.raises(InputError, match=message):
        load_plybook(path)
