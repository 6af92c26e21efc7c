"""Plybook and cell loading on the committed samples and on hand-written plybooks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from analysis_helpers import R, cylinder_point, rect_ply, write_book
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plyteam.core.base.errors import InputError
from plyteam.core.geometry import meshing
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook

ROOT = Path(__file__).resolve().parents[1]
SEMI = ROOT / "samples" / "semicylinder" / "plybook.json"
DOME = ROOT / "samples" / "dome" / "plybook.json"


def test_semicylinder_sample_loads():
    book = load_plybook(SEMI)
    assert [p.id for p in book.plies] == [f"P{k:02d}" for k in range(1, 24)]
    assert [p.sequence for p in book.plies] == list(range(1, 24))
    assert book.default_cell == SEMI.parent / "cell.json"
    assert book.tool.shape["type"] == "half_cylinder" and len(book.tool.faces) > 0
    assert any(p.material.air_permeable for p in book.plies)
    assert book.ply("P07").source == "outline+mapping"  # the hand-written ply
    for p in book.plies:
        assert 500 <= len(p.vertices) <= 1500, p.id  # small enough for a fast cloth simulation
        assert p.uv.shape == (len(p.vertices), 2)
        assert p.outline.is_valid and p.outline.area > 0
        # the crown sits at z = 1800; every ply lies on the mould within its stack height
        radial = np.hypot(p.vertices[:, 1], p.vertices[:, 2] - 800.0)
        assert np.all((radial > R) & (radial < R + 3.0)), p.id


def test_dome_sample_loads_with_a_mesh_tool():
    book = load_plybook(DOME)
    assert book.tool.shape is None and book.tool.source.endswith("tool.obj")
    assert len(book.plies) == 11
    cell = load_cell(book.default_cell)
    assert {g.type.curvature for r in cell.robots for g in r.grippers} == {"single", "double"}


def test_sample_cell_matches_the_documented_layout():
    cell = load_cell(SEMI.parent / "cell.json")
    assert [r.id for r in cell.robots] == ["R1", "R2"]
    r1, r2 = cell.robots
    assert r1.axis.origin_mm[1] < 0 < r2.axis.origin_mm[1]
    assert [g.id for g in r1.grippers] == ["R1.G1", "R1.G2"]
    assert [g.type.name for g in r2.grippers] == ["snake", "snake", "needle"]
    assert set(cell.gripper_types) >= {"snake", "needle", "conformal"}
    assert r1.axis.point(r1.table_axis_mm)[0] == pytest.approx(-1500.0)  # picks at the table


def test_outline_ply_is_draped_isometrically(tmp_path):
    path = write_book(tmp_path / "b", [rect_ply("A", 1, 500, -200, 1000, 400)])
    ply = load_plybook(path).ply("A")
    assert ply.outline.area == pytest.approx(400_000)
    assert ply.outline.bounds == pytest.approx((0, 0, 1000, 400))
    want = cylinder_point(ply.uv[:, 0] + 500, ply.uv[:, 1] - 200)
    assert np.abs(ply.vertices - want).max() < 1e-9


def test_units_scale_geometry_but_not_mm_fields(tmp_path):
    mm = tmp_path / "mm"
    m = tmp_path / "m"
    write_book(mm, [rect_ply("A", 1, 500, -200, 1000, 400)])
    ply_m = rect_ply("A", 1, 500, -200, 1000, 400)
    ply_m["outline"] = [[x / 1000, y / 1000] for x, y in ply_m["outline"]]
    write_book(m, [ply_m], units="m")
    a, b = load_plybook(mm / "plybook.json").ply("A"), load_plybook(m / "plybook.json").ply("A")
    assert b.outline.area == pytest.approx(a.outline.area)
    assert np.allclose(a.vertices, b.vertices)


@pytest.mark.slow
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    length=st.floats(150, 2500),
    width=st.floats(150, 1200),
    x=st.floats(0, 1500),
    s=st.floats(-1400, 200),
    cut=st.floats(0.0, 0.45),
)
def test_obj_round_trip_keeps_mesh_and_flat_pattern(tmp_path_factory, length, width, x, s, cut):
    """Writing a draped ply as OBJ and loading it back gives the same mesh, UV and outline."""
    from shapely.geometry import Polygon

    c = cut * min(length, width)
    outline = Polygon([(0, 0), (length, 0), (length, width - c), (length - c, width), (0, width)])
    uv, faces = meshing.triangulate_polygon(outline, 300)
    verts = cylinder_point(uv[:, 0] + x, uv[:, 1] + s)
    folder = tmp_path_factory.mktemp("rt")
    (folder / "meshes").mkdir()
    meshing.write_obj(folder / "meshes" / "A.obj", verts, faces, uv)
    doc = {
        "format": "plyteam.plybook/1",
        "units": "mm",
        "tool": {
            "shape": {"type": "half_cylinder", "radius_mm": R, "length_mm": 4000, "origin_mm": [0, 0, 800]}
        },
        "plies": [{"id": "A", "sequence": 1, "material": {"name": "m"}, "mesh": "meshes/A.obj"}],
    }
    (folder / "plybook.json").write_text(json.dumps(doc))
    ply = load_plybook(folder / "plybook.json").ply("A")
    assert np.abs(ply.vertices - verts).max() < 1e-3  # OBJ keeps 4 decimals
    assert np.abs(ply.uv - uv).max() < 1e-3
    assert ply.outline.area == pytest.approx(outline.area, rel=1e-5)
    assert ply.outline.symmetric_difference(outline).area < 1e-3 * outline.length
    draped = (
        np.linalg.norm(
            np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]]), axis=1
        ).sum()
        / 2
    )
    assert draped == pytest.approx(outline.area, rel=2e-3)  # the cylinder is developable


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(units="furlong"), "unknown units 'furlong'"),
        (
            lambda d: d["plies"][0].update(outline=[[0, 0], [100, 100], [100, 0], [0, 100]]),
            "not a simple polygon",
        ),
        (lambda d: d["plies"][0].update(outline=[[0, 0], [100, 0], [200, 0]]), "zero area"),
        (lambda d: d["plies"][0].update(mapping={"type": "torus"}), "unknown mapping type 'torus'"),
        (lambda d: d["plies"].append(dict(d["plies"][0])), "ply id A is used twice"),
        (lambda d: d["plies"][0].update(material="unobtainium"), "material 'unobtainium'"),
        (lambda d: d["plies"][0].pop("outline"), "needs a 'mesh' file or an 'outline'"),
    ],
)
def test_bad_plybooks_name_the_problem(tmp_path, mutate, message):
    path = write_book(tmp_path / "b", [rect_ply("A", 1, 500, -200, 400, 400)])
    doc = json.loads(path.read_text())
    mutate(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=message) as info:
        load_plybook(path)
    assert str(path) in str(info.value)


def test_bad_mesh_files(tmp_path):
    path = write_book(
        tmp_path / "b", [{"id": "A", "sequence": 1, "material": {"name": "m"}, "mesh": "gone.obj"}]
    )
    with pytest.raises(InputError, match=r"ply A: mesh file .*gone.obj not found"):
        load_plybook(path)
    (tmp_path / "b" / "nouv.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    doc = json.loads(path.read_text())
    doc["plies"][0]["mesh"] = "nouv.obj"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="ply A: mesh nouv.obj has no UV coordinates"):
        load_plybook(path)


def test_malformed_json_names_line_and_column(tmp_path):
    path = tmp_path / "plybook.json"
    path.write_text('{"units": "mm",\n  "plies": [}\n')
    with pytest.raises(InputError, match=r"malformed JSON at line 2 column"):
        load_plybook(path)


def test_bad_cell(tmp_path):
    cell = json.loads((SEMI.parent / "cell.json").read_text())
    cell["robots"][0]["grippers"][0]["type"] = "magnet"
    (tmp_path / "cell.json").write_text(json.dumps(cell))
    with pytest.raises(InputError, match="robot R1: gripper R1.G1 has unknown type 'magnet'"):
        load_cell(tmp_path / "cell.json")


def test_normalised_texture_uvs_are_rejected(tmp_path):
    from shapely.geometry import box

    uv, faces = meshing.triangulate_polygon(box(0, 0, 800, 400), 200)
    (tmp_path / "b").mkdir()
    meshing.write_obj(tmp_path / "b" / "A.obj", cylinder_point(uv[:, 0], uv[:, 1]), faces, uv / 800.0)
    path = write_book(
        tmp_path / "b", [{"id": "A", "sequence": 1, "material": {"name": "m"}, "mesh": "A.obj"}]
    )
    with pytest.raises(InputError, match="ply A: flat pattern of A.obj: UV area .* not normalised texture"):
        load_plybook(path)


@pytest.mark.parametrize("suffix", ["ply", "glb"])
def test_other_mesh_formats_carry_the_flat_pattern(tmp_path, suffix):
    """PLY and GLB written by trimesh (float32) load to the same ply as OBJ."""
    import trimesh
    from shapely.geometry import box

    uv, faces = meshing.triangulate_polygon(box(0, 0, 800, 400), 200)
    verts = cylinder_point(uv[:, 0] + 500, uv[:, 1] - 200)
    mesh = trimesh.Trimesh(verts, faces, visual=trimesh.visual.TextureVisuals(uv=uv), process=False)
    (tmp_path / "b").mkdir()
    mesh.export(tmp_path / "b" / f"A.{suffix}")
    path = write_book(
        tmp_path / "b", [{"id": "A", "sequence": 1, "material": {"name": "m"}, "mesh": f"A.{suffix}"}]
    )
    ply = load_plybook(path).ply("A")
    assert ply.outline.area == pytest.approx(320_000, rel=1e-5)
    assert np.abs(ply.vertices - verts).max() < 1e-3


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda c: c["robots"][1].update(table_axis_mm=9000), "robot R2: 'table_axis_mm' 9000 lies outside"),
        (lambda c: c["robots"][0].update(span_min_mm=2000), "robot R1: 'span_max_mm' is below 'span_min_mm'"),
        (
            lambda c: c["robots"][0]["axis"].update(speed_mm_s=0),
            "robot R1 axis: 'speed_mm_s' must be a number in 1..100000 mm/s, not 0",
        ),
        (lambda c: c.update(units="m"), "unknown units 'm'"),
        (
            lambda c: c["gripper_types"]["snake"].update(curvature="wavy"),
            "gripper type snake: 'curvature' must be",
        ),
    ],
)
def test_cell_values_are_checked(tmp_path, mutate, message):
    cell = json.loads((SEMI.parent / "cell.json").read_text())
    mutate(cell)
    (tmp_path / "cell.json").write_text(json.dumps(cell))
    with pytest.raises(InputError, match=message):
        load_cell(tmp_path / "cell.json")
