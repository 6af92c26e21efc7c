"""Which side the gripper touches: a flat pattern seen from the mould side, and a ply off the tool.

Ply A (1000 x 400 mm on the crown of the R 1000 half cylinder, u along +X, v round the arc towards +Y)
has outward normal X x Y = +Z with UV counter-clockwise. Mirroring u (the pattern seen from inside)
turns its normals into the tool; ``flip_uv`` mirrors it back.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from analysis_helpers import PREPREG, TOOL, Z_AXIS, R, cylinder_point
from plyteam.core.base.errors import InputError
from plyteam.core.cli.main import main
from plyteam.core.geometry import meshing
from plyteam.core.geometry.measures import face_normals
from plyteam.core.inputs.plybook import load_plybook
from shapely.geometry import Polygon


def _book(folder, mirror=False, lift=0.0, **ply):
    (folder / "meshes").mkdir(parents=True)
    uv, faces = meshing.triangulate_polygon(Polygon([[0, -200], [1000, -200], [1000, 200], [0, 200]]), 400)
    uv = uv + [500, 0]
    verts = cylinder_point(uv[:, 0], uv[:, 1], lift)
    meshing.write_obj(folder / "meshes" / "A.obj", verts, faces, uv * ([-1, 1] if mirror else [1, 1]))
    doc = {
        "units": "mm",
        "tool": TOOL,
        "plies": [{"id": "A", "material": PREPREG, "mesh": "meshes/A.obj"} | ply],
    }
    (folder / "plybook.json").write_text(json.dumps(doc))
    return folder / "plybook.json"


def test_mould_side_pattern_stops_with_the_fix(tmp_path, capsys):
    path = _book(tmp_path / "b", mirror=True)
    assert main(["analyze", str(path), "--out", str(tmp_path / "a.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "ply A: flat pattern is seen from the mould side" in err and '"flip_uv": true' in err
    assert "100% of its area" in err


@pytest.mark.slow
def test_flip_uv_accepts_and_restores_the_gripper_side(tmp_path):
    good = load_plybook(_book(tmp_path / "g")).plies[0]
    flipped = load_plybook(_book(tmp_path / "f", mirror=True, flip_uv=True)).plies[0]
    assert flipped.uv == pytest.approx(good.uv, abs=1e-3)
    assert flipped.outline.equals_exact(good.outline, 1e-3)


def test_correct_pattern_lifted_by_a_stack_passes(tmp_path):
    ply = load_plybook(_book(tmp_path / "g", lift=2.0)).plies[0]
    assert ply.source.endswith("A.obj")
    # kept as exported: every vertex 2 mm outside the R 1000 crown (a lone ply is neither snapped onto
    # the tool nor lifted again), along the axis from x = 500 to 1500 mm as meshed
    radius = np.hypot(ply.vertices[:, 1], ply.vertices[:, 2] - Z_AXIS)
    assert radius == pytest.approx(np.full(len(radius), R + 2.0), abs=1e-3)
    assert (ply.vertices[:, 0].min(), ply.vertices[:, 0].max()) == pytest.approx((500.0, 1500.0), abs=1e-3)
    # and seen from the gripper's side: every face normal points away from the cylinder's axis
    n, area = face_normals(ply.vertices, ply.faces, ply.uv)
    centre = ply.vertices[ply.faces].mean(axis=1)
    radial = np.column_stack([np.zeros(len(centre)), centre[:, 1], centre[:, 2] - Z_AXIS])
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", n, radial).min() > 0.99
    # its area is the flat pattern's 1000 x 400 mm, stretched by the 2 mm lift: x (1002 / 1000) on the arc
    assert area.sum() == pytest.approx(1000 * 400 * (R + 2.0) / R, rel=5e-4)


def test_ply_off_the_tool_is_named(tmp_path):
    with pytest.raises(InputError, match=r"ply A lies 500 mm off the tool surface .*'transform'"):
        load_plybook(_book(tmp_path / "g", lift=500.0))


def test_flip_uv_must_be_boolean(tmp_path):
    with pytest.raises(InputError, match="ply A: 'flip_uv' must be true or false"):
        load_plybook(_book(tmp_path / "g", flip_uv="yes"))


def test_tool_normals_face_up_on_an_open_mesh_wound_inwards():
    from plyteam.core.geometry.surface import orient_outward
    from plyteam.core.geometry.tool import tool_mesh

    v, f = tool_mesh(TOOL["shape"], "t")
    v2, f2 = orient_outward(v, f[:, ::-1])  # wound into the mould
    tri = v2[f2]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    radial = tri.mean(axis=1) - [0, 0, 0]
    radial[:, 0] = 0
    radial[:, 2] -= 800
    assert np.all(np.einsum("ij,ij->i", n, radial) > 0)
