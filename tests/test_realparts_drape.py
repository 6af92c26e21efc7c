"""Kinematic draping invariants, checked against the analytic surfaces (not the code's own output).

Cylinder R 1000 (developable): a 600 x 600 mm ply draped with the warp at 45 degrees to the axis must
not shear (< 0.5 deg), keep its area (< 0.5 %) and lie on the cylinder (| r - R | < 0.1 mm).
Hemisphere R 1000 from the pole, warp along +X: the net is symmetric about both fibre generators, so
|shear| is mirror-symmetric in i and in j; every net segment has the step's length (< 0.5 %); nodes on
the sphere (| |x| - R | < 0.1 mm, the icosphere's chord sag is 0.04 mm). Reference for the shear: in a
Chebyshev net the angle w between the fibres obeys d2w/du dv = -K sin w (Hazzidakis), with K = 1/R^2
and w = 90 deg along the orthogonal generators; so the shear is K·u·v to leading order, 0.395^2 rad =
8.94 deg at the corner cell (centre u = v = 395 mm), 0.11 deg at the cell beside the generator.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from plyteam.core.base.errors import InputError
from plyteam.core.drape.net import drape_outline
from plyteam.core.geometry.surface import TriSurface
from shapely.geometry import Polygon, box

R = 1000.0


def cylinder_mesh(length=1200.0, nx=25, nt=721):
    x, t = np.meshgrid(np.linspace(0, length, nx), np.linspace(-np.pi / 2, np.pi / 2, nt), indexing="ij")
    v = np.column_stack([x.ravel(), R * np.sin(t.ravel()), R * np.cos(t.ravel())])
    idx = np.arange(nx * nt).reshape(nx, nt)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


@pytest.fixture(scope="module")
def cylinder():
    return TriSurface(*cylinder_mesh(), edge_mm=25.0)


@pytest.fixture(scope="module")
def hemisphere():
    m = trimesh.creation.icosphere(subdivisions=6, radius=R)
    keep = m.triangles_center[:, 2] > 0.0
    return TriSurface(m.vertices, m.faces[keep])


@pytest.mark.slow
def test_cylinder_drape_is_isometric(cylinder):
    d = drape_outline(cylinder, box(0, 0, 600, 600), np.array([600.0, 0, R]), np.array([1.0, 1.0, 0]), 10.0)
    assert d.max_shear_deg < 0.5
    tri = d.vertices[d.faces]
    draped = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    assert draped == pytest.approx(600 * 600, rel=0.005)
    r = np.hypot(d.vertices[:, 1], d.vertices[:, 2])
    assert np.abs(r - R).max() < 0.1
    nodes = d.net.xyz[np.all(np.isfinite(d.net.xyz), axis=2)]
    assert np.abs(np.hypot(nodes[:, 1], nodes[:, 2]) - R).max() < 0.1
    # the warp at 45 degrees is a helix: the flat distance from the seed is kept along it
    g = d.net.xyz[d.net.i0 + 20, d.net.j0]
    theta = np.arctan2(g[1], g[2])
    assert np.hypot(g[0] - 600, R * theta) == pytest.approx(200.0, abs=0.05)


def test_hemisphere_net_symmetric_with_exact_segments(hemisphere):
    d = drape_outline(
        hemisphere,
        box(-400, -400, 400, 400),
        np.array([0, 0, R]),
        np.array([1.0, 0, 0]),
        10.0,
        seed_uv=np.zeros(2),
    )
    x = d.net.xyz
    assert d.net.i0 == x.shape[0] - 1 - d.net.i0 and d.net.j0 == x.shape[1] - 1 - d.net.j0  # symmetric range
    seg = np.concatenate(
        [
            np.linalg.norm(np.diff(x, axis=0), axis=2).ravel(),
            np.linalg.norm(np.diff(x, axis=1), axis=2).ravel(),
        ]
    )
    seg = seg[np.isfinite(seg)]
    assert np.abs(seg / 10.0 - 1).max() < 0.005
    nodes = x[np.all(np.isfinite(x), axis=2)]
    assert np.abs(np.linalg.norm(nodes, axis=1) - R).max() < 0.1
    s = np.abs(d.net.cell_shear_deg())
    inner = s[1:-1, 1:-1]  # the cells of the ply (the margin ring may be partly off)
    assert np.nanmax(np.abs(inner - inner[::-1, :])) < 0.2
    assert np.nanmax(np.abs(inner - inner[:, ::-1])) < 0.2
    c = inner.shape[0] // 2
    assert inner[c, c] < 0.2 and inner[c - 1, c - 1] < 0.2  # at the seed
    assert inner[0, 0] == pytest.approx(np.degrees(0.395**2), rel=0.02)
    assert inner[0, c] == pytest.approx(np.degrees(0.395 * 0.005), abs=0.03)
    assert inner[10, 30] == pytest.approx(np.degrees(0.295 * 0.095), rel=0.03)


def test_seed_off_the_tool(cylinder):
    with pytest.raises(InputError, match=r"seed point \(600.0, 0.0, 1050.0\) mm is 50.0 mm off the tool"):
        drape_outline(
            cylinder, box(0, 0, 300, 300), np.array([600.0, 0, R + 50]), np.array([1.0, 0, 0]), 10.0
        )


def test_boundary_larger_than_the_tool(cylinder):
    with pytest.raises(InputError, match="the ply does not fit on the tool"):
        drape_outline(cylinder, box(0, 0, 2000, 300), np.array([600.0, 0, R]), np.array([1.0, 0, 0]), 10.0)


@pytest.mark.slow
def test_l_shaped_outline_keeps_its_flat_pattern(cylinder):
    poly = Polygon([[0, 0], [500, 0], [500, 150], [150, 150], [150, 500], [0, 500]])
    d = drape_outline(cylinder, poly, np.array([600.0, 0, R]), np.array([1.0, 0, 0]), 10.0)
    from plyteam.core.geometry.meshing import outline_loops

    out, _l, _h = outline_loops(d.uv, d.faces)
    assert out.area == pytest.approx(poly.area, rel=1e-6)


@pytest.mark.slow
def test_boundary_curve_on_the_tool_gives_the_flat_pattern(cylinder):
    """The corners of the developed rectangle x 300..900, arc -200..200 on the cylinder (the edges
    between them follow the surface): unrolled about the seed at its centre, the flat pattern is the
    600 x 400 rectangle centred on (0, 0)."""
    from plyteam.core.drape.net import drape_boundary

    corners = np.array([[300, -200], [900, -200], [900, 200], [300, 200]], float)
    pts = np.column_stack([corners[:, 0], R * np.sin(corners[:, 1] / R), R * np.cos(corners[:, 1] / R)])
    d = drape_boundary(cylinder, pts, np.array([600.0, 0, R]), np.array([1.0, 0, 0]), 10.0)
    from plyteam.core.geometry.meshing import outline_loops

    out, _l, _h = outline_loops(d.uv, d.faces)
    assert out.area == pytest.approx(600 * 400, rel=0.003)
    assert out.bounds == pytest.approx((-300, -200, 300, 200), abs=1.0)
    assert d.max_shear_deg < 0.5


def test_boundary_point_off_the_tool(cylinder):
    from plyteam.core.drape.net import drape_boundary

    pts = np.array([[300, 0, R], [900, 0, R], [900, 100, R + 30], [300, 100, R]], float)
    with pytest.raises(InputError, match="boundary point 2 is .* mm off the tool surface"):
        drape_boundary(cylinder, pts, np.array([600.0, 0, R]), np.array([1.0, 0, 0]), 10.0)


@pytest.mark.slow
def test_analyze_flags_a_ply_sheared_beyond_its_locking_angle(tmp_path, capsys):
    """A 500 x 500 ply draped from the pole of a R 1000 dome shears about K u v = 0.245^2 rad = 3.4 deg
    in its corner cells: beyond a 2 deg locking angle (flagged), within the 40 deg woven default."""
    import json

    from plyteam.core.cli.main import main
    from plyteam.core.geometry.meshing import write_obj
    from plyteam.core.synthetic.books import cell_document

    m = trimesh.creation.icosphere(subdivisions=5, radius=R)
    faces = m.faces[m.triangles_center[:, 2] > 0]
    (tmp_path / "b").mkdir()
    write_obj(tmp_path / "b" / "dome.obj", m.vertices + [1500, 0, 0], faces, np.zeros((len(m.vertices), 2)))
    cell = cell_document(3000.0)
    cell["robots"][0]["grippers"].append({"id": "R1.G3", "type": "conformal", "mount": "tool changer"})
    drape = {
        "seed_mm": [1500, 0, R],
        "direction": [1, 0, 0],
        "outline": [[0, 0], [500, 0], [500, 500], [0, 500]],
    }
    plies = [
        {"id": "STIFF", "material": {"name": "stiff", "locking_angle_deg": 2}, "drape": drape},
        {
            "id": "WOVEN",
            "sequence": 2,
            "material": {"name": "woven"},
            "drape": drape | {"seed_mm": [1500, 0, R]},
        },
    ]
    doc = {"units": "mm", "tool": {"mesh": "dome.obj"}, "plies": plies, "lift": "none"}
    (tmp_path / "b" / "plybook.json").write_text(json.dumps(doc))
    (tmp_path / "b" / "cell.json").write_text(json.dumps(cell))
    out = tmp_path / "a.json"
    assert (
        main(
            [
                "analyze",
                str(tmp_path / "b" / "plybook.json"),
                "--out",
                str(out),
                "--plots",
                str(tmp_path / "plots"),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    res = {p["id"]: p for p in json.loads(out.read_text())["plies"]}
    assert res["STIFF"]["max_shear_deg"] == pytest.approx(np.degrees(0.245**2), rel=0.06)
    assert res["STIFF"]["shear_locked"] and not res["WOVEN"]["shear_locked"]
    assert "warning: ply STIFF shears" in text and "warning: ply WOVEN" not in text
    assert (tmp_path / "plots" / "shear.png").stat().st_size > 10_000
