"""Trimming the drape at the tool's boundary, and seeds on it; answers worked out by hand.

Flat plate 600 x 600 mm with a circular hole, radius r = 103 mm about (305, 305) (a 360-gon: its area
is pi r^2 (1 - 1.3e-5), 0.4 mm2 less), draped at s = 10 mm from (100, 100) with the warp along +X: the
net's nodes are the lattice (10 i, 10 j), none within 1.7 mm of the circle, so exactly the cells with a
corner inside the circle leave the tool (counted here by brute force over the lattice: 373). The cut
follows the zero line of the distance to the rim, linear on each cell's two triangles: the distance
rho - r is convex, so the linear interpolant lies above it and the cut region lies inside the hole, by
at most s^2 / (4 (r - s)) radially (interpolation error (1/2) M R_c^2, curvature M <= 1/(r - s),
circumradius R_c = s / sqrt 2): the trimmed area is within [pi r^2 - 2 pi r s^2 / (4 (r - s)), pi r^2].

Half cylinder R 1000, x 0..1200 (developable), net step 20 mm: seeded on its corner (x = 0, on the -Y rim) with the warp
along the axis, the net of the whole developed rectangle 1200 x pi R lies on the cylinder, unsheared,
and its draped area is the flat one.
"""

from __future__ import annotations

import numpy as np
import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.drape.net import drape_outline
from plyteam.core.geometry.meshing import outline_loops, triangulate_polygon
from plyteam.core.geometry.surface import TriSurface
from shapely.geometry import Point, box

S = 10.0
HOLE_C, HOLE_R = np.array([305.0, 305.0]), 103.0
R = 1000.0


def _area(d) -> float:
    tri = d.vertices[d.faces]
    return 0.5 * float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())


@pytest.fixture(scope="module")
def holed_plate():
    poly = box(0, 0, 600, 600).difference(Point(HOLE_C).buffer(HOLE_R, quad_segs=90))
    uv, faces = triangulate_polygon(poly, 3000)
    return TriSurface(np.column_stack([uv, np.zeros(len(uv))]), faces, edge_mm=25.0)


def _lattice_cells_in_hole() -> int:
    i, j = np.meshgrid(np.arange(0, 61), np.arange(0, 61), indexing="ij")
    rho = np.hypot(S * i - HOLE_C[0], S * j - HOLE_C[1])
    assert np.abs(rho - HOLE_R).min() > 1.0  # no node on the rim: each is plainly on or off the tool
    off = rho < HOLE_R
    return int((off[:-1, :-1] | off[1:, :-1] | off[:-1, 1:] | off[1:, 1:]).sum())


def test_hole_in_a_plate_is_trimmed_cell_by_cell(holed_plate):
    outline = box(50, 50, 550, 550)
    d = drape_outline(
        holed_plate,
        outline,
        np.array([100.0, 100, 0]),
        np.array([1.0, 0, 0]),
        S,
        np.array([100.0, 100]),
        trim=True,
    )
    assert d.trim is not None
    assert d.trim.cells == _lattice_cells_in_hole() == 373
    exact = np.pi * HOLE_R**2
    bound = 2 * np.pi * HOLE_R * S**2 / (4 * (HOLE_R - S))
    assert exact - bound <= d.trim.area_mm2 <= exact
    assert d.flat.area == pytest.approx(outline.area - d.trim.area_mm2, abs=1e-6)
    # one region, in the hole, and the mesh has the hole in its flat pattern and none of it on the tool
    assert len(d.trim.regions) == 1
    assert np.hypot(*(np.array(d.trim.regions[0].world_mm[:2]) - HOLE_C)) < HOLE_R
    flat, _outer, holes = outline_loops(d.uv, d.faces)
    assert len(holes) == 1
    assert flat.area == pytest.approx(d.flat.area, rel=2e-3)
    assert np.hypot(d.vertices[:, 0] - HOLE_C[0], d.vertices[:, 1] - HOLE_C[1]).min() > HOLE_R - 0.5
    assert np.abs(d.vertices[:, 2]).max() < 1e-6
    # beyond the hole the net is on the plate again, as a square lattice (a plate does not shear)
    x = d.net.xyz
    far = (d.net.i0 + 40, d.net.j0 + 40)  # flat (500, 500): past the hole from the seed
    assert d.net.on_tool[far]
    assert x[far] == pytest.approx([500.0, 500.0, 0.0], abs=1e-6)
    assert d.max_shear_deg < 1e-6


def test_without_trim_the_hole_is_refused(holed_plate):
    with pytest.raises(InputError, match="the ply does not fit on the tool"):
        drape_outline(
            holed_plate,
            box(50, 50, 550, 550),
            np.array([100.0, 100, 0]),
            np.array([1.0, 0, 0]),
            S,
            np.array([100.0, 100]),
        )


def test_outline_past_the_plate_edge_is_cut_at_the_edge(holed_plate):
    """A 300 x 200 outline from (450, 50): its part past x = 600 (150 x 200 mm) is cut away at the
    edge; the edge lies on cell sides (nodes at x = 600 on the plate), so the cut is exact."""
    outline = box(450, 50, 750, 250)
    d = drape_outline(
        holed_plate,
        outline,
        np.array([500.0, 100, 0]),
        np.array([1.0, 0, 0]),
        S,
        np.array([500.0, 100]),
        trim=True,
    )
    assert d.trim.area_mm2 == pytest.approx(150 * 200, abs=0.5)
    assert d.trim.cells == 15 * 20
    assert d.flat.bounds == pytest.approx((450, 50, 600, 250), abs=1e-3)
    assert d.vertices[:, 0].max() == pytest.approx(600.0, abs=1e-3)
    assert _area(d) == pytest.approx(150 * 200, rel=1e-6)


def cylinder_mesh(length=1200.0, nx=25, nt=721):
    x, t = np.meshgrid(np.linspace(0, length, nx), np.linspace(-np.pi / 2, np.pi / 2, nt), indexing="ij")
    v = np.column_stack([x.ravel(), R * np.sin(t.ravel()), R * np.cos(t.ravel())])
    idx = np.arange(nx * nt).reshape(nx, nt)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def test_seed_on_a_corner_covers_the_developable_half_cylinder():
    cyl = TriSurface(*cylinder_mesh(), edge_mm=25.0)
    flat = box(0, 0, 1200, np.pi * R)
    step = 20.0
    d = drape_outline(
        cyl, flat, np.array([0.0, -R, 0.0]), np.array([1.0, 0, 0]), step, np.zeros(2), trim=True
    )
    net = d.net
    ni, nj = 61, int(np.pi * R // step) + 1  # the nodes of the developed rectangle, the seed at (0, 0)
    nodes = net.xyz[net.i0 : net.i0 + ni, net.j0 : net.j0 + nj]
    assert net.on_tool[net.i0 : net.i0 + ni, net.j0 : net.j0 + nj].all()
    assert np.abs(np.hypot(nodes[..., 1], nodes[..., 2]) - R).max() < 0.1
    assert np.abs(net.node_shear_deg()[net.i0 : net.i0 + ni, net.j0 : net.j0 + nj]).max() < 0.05
    assert d.max_shear_deg < 0.05
    assert not d.node_locked(0.05)[net.i0 : net.i0 + ni, net.j0 : net.j0 + nj].any()
    # a weft is a hoop: node j lies at the angle j s / R from the -Y rim
    theta = np.arctan2(nodes[30, :, 2], -nodes[30, :, 1])
    assert theta == pytest.approx(np.arange(nj) * step / R, abs=1e-4)
    assert _area(d) == pytest.approx(flat.area, rel=1e-3)
    assert d.trim.area_mm2 < 1e-3 * flat.area
    assert np.abs(np.hypot(d.vertices[:, 1], d.vertices[:, 2]) - R).max() < 0.1


def _plate_obj(path, size=600.0):
    from plyteam.core.geometry.meshing import write_obj

    uv, faces = triangulate_polygon(box(0, 0, size, size), 800)
    write_obj(path, np.column_stack([uv, np.zeros(len(uv))]), faces, np.zeros_like(uv))


def _dxf(path, pts):
    import ezdxf

    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4
    doc.modelspace().add_lwpolyline(pts, close=True)
    doc.saveas(path)


def test_cli_trims_an_outline_past_the_edge_and_writes_the_cut_pattern(tmp_path, capsys):
    """Plate 0..600 mm; outline 800 x 300 seeded at its point (300, 150) = plate (300, 150): the part
    past x = 600, 200 x 300 mm = 25 % of the outline, 20 x 30 cells, is cut. Nodes on the plate: x = 0..600
    (61) by y = 0..310 (32: the net's margin row at y = -10 is off it) = 1952."""
    from plyteam.core.cli.main import main
    from plyteam.core.inputs.cad import read_dxf_outline

    _plate_obj(tmp_path / "plate.obj")
    _dxf(tmp_path / "ply.dxf", [(0, 0), (800, 0), (800, 300), (0, 300)])
    args = ["drape", str(tmp_path / "plate.obj"), str(tmp_path / "ply.dxf"), "--seed", "300", "150", "0"]
    args += ["--direction", "1", "0", "0", "--seed-uv", "300", "150", "--out", str(tmp_path / "ply.obj")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "the ply does not fit on the tool" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "ply.obj").exists()
    more = ["--trim", "--pattern", str(tmp_path / "cut.dxf"), "--nodes", str(tmp_path / "nodes.csv")]
    assert main(args + more) == 0
    out = capsys.readouterr().out
    assert "trimmed at the tool's boundary: 600 cells, 60000 mm2 (25.00 % of the outline)" in out
    assert "nodes on the tool 1952, locked (shear > 40 deg) 0" in out
    cut = read_dxf_outline(tmp_path / "cut.dxf", "test")
    assert cut.bounds == pytest.approx((0, 0, 600, 300), abs=1e-3)
    assert cut.area == pytest.approx(600 * 300, abs=1e-2)
    rows = (tmp_path / "nodes.csv").read_text().splitlines()
    assert rows[0] == "i,j,u_mm,v_mm,x_mm,y_mm,z_mm,on_tool,shear_deg,locked"
    cols = np.array([r.split(",")[:8] for r in rows[1:]], float)
    assert int(cols[:, 7].sum()) == 1952
    on = cols[cols[:, 7] == 1]
    assert (
        np.abs(on[:, 4] - on[:, 2]).max() < 1e-3 and np.abs(on[:, 5] - on[:, 3]).max() < 1e-3
    )  # flat = plate


def test_plybook_drape_trim_must_be_a_boolean(tmp_path):
    from plyteam.core.drape.spec import drape_ply
    from plyteam.core.inputs.frames import IDENTITY

    surface = TriSurface(np.array([[0, 0, 0], [600, 0, 0], [0, 600, 0.0]]), np.array([[0, 1, 2]]))
    d = {"seed_mm": [100, 100, 0], "direction": [1, 0, 0], "outline": [[0, 0], [50, 0], [0, 50]]}
    with pytest.raises(InputError, match=r"ply P1: drape: 'trim' must be true or false, not 'yes'"):
        drape_ply({**d, "trim": "yes"}, surface, tmp_path, 1.0, IDENTITY, "ply P1")


def test_seed_curve_along_a_helix_steers_the_warp():
    """Helix at 30 deg to the axis of the R 1000 cylinder through (600, 0, R), given as a polyline (5 mm
    in x); the direction given is the axis (+X), so only the curve turns the warp. On a developable
    surface the net is the flat lattice rolled on: every warp segment at 30 deg to the axis, the warp
    generator's nodes on the helix (arc = (x - 600) tan 30 deg)."""
    cyl = TriSurface(*cylinder_mesh(), edge_mm=25.0)
    x = np.arange(100.0, 1100.0 + 1e-9, 5.0)
    arc = (x - 600.0) * np.tan(np.radians(30.0))
    helix = np.column_stack([x, R * np.sin(arc / R), R * np.cos(arc / R)])
    d = drape_outline(
        cyl,
        box(-200, -150, 200, 150),
        np.array([600.0, 0, R]),
        np.array([1.0, 0, 0]),
        S,
        np.zeros(2),
        seed_curve=helix,
    )
    xyz = d.net.xyz
    seg = np.diff(xyz, axis=0).reshape(-1, 3)
    seg = seg[np.all(np.isfinite(seg), axis=1)]
    to_axis = np.degrees(np.arccos(np.abs(seg[:, 0]) / np.linalg.norm(seg, axis=1)))
    assert np.abs(to_axis - 30.0).max() < 0.5
    gen = xyz[:, d.net.j0]
    gen = gen[np.all(np.isfinite(gen), axis=1)]
    assert len(gen) == xyz.shape[0]
    on_helix = R * np.arctan2(gen[:, 1], gen[:, 2]) - (gen[:, 0] - 600.0) * np.tan(np.radians(30.0))
    assert np.abs(on_helix).max() < 0.1
    assert d.max_shear_deg < 0.5


def test_seed_curve_that_is_no_geodesic_is_followed():
    """A circular arc of radius 1000 mm on a plate (a geodesic would be straight): the warp generator's
    nodes lie on the arc (chord sag of a 10 mm step: 0.0125 mm) and its segments turn with the arc's
    tangent, within 0.5 deg of the tangent at the segment's midpoint."""
    uv, faces = triangulate_polygon(box(-100, -100, 700, 700), 1500)
    plate = TriSurface(np.column_stack([uv, np.zeros(len(uv))]), faces, edge_mm=25.0)
    rc, centre = 1000.0, np.array([300.0, 300.0 - 1000.0])
    t = np.linspace(-0.3, 0.3, 601)
    arc = np.column_stack([centre[0] + rc * np.sin(t), centre[1] + rc * np.cos(t), np.zeros_like(t)])
    d = drape_outline(
        plate,
        box(-150, -100, 150, 100),
        np.array([300.0, 300, 0]),
        np.array([1.0, 0, 0]),
        S,
        np.zeros(2),
        seed_curve=arc,
    )
    gen = d.net.xyz[:, d.net.j0]
    assert np.all(np.isfinite(gen))
    assert np.abs(np.hypot(gen[:, 0] - centre[0], gen[:, 1] - centre[1]) - rc).max() < 0.02
    mid = (gen[1:] + gen[:-1]) / 2
    tangent = np.degrees(np.arctan2(-(mid[:, 0] - centre[0]), mid[:, 1] - centre[1]))
    heading = np.degrees(np.arctan2(np.diff(gen[:, 1]), np.diff(gen[:, 0])))
    assert np.abs(heading - tangent).max() < 0.5
    assert np.ptp(heading) > 15.0  # it does turn: 300 mm of a 1000 mm radius is 17 deg


def test_trimming_that_splits_the_ply_is_refused_in_one_line():
    """Two plates 0..280 and 320..600 mm (a 40 mm gap): an outline across the gap would be two pieces,
    each 270 x 200 mm from x = 10 (the seed's side) and 280 x 200 beyond; a ply is one piece."""
    parts = []
    for x0, x1 in ((0.0, 280.0), (320.0, 600.0)):
        uv, faces = triangulate_polygon(box(x0, 0, x1, 600), 600)
        parts.append((np.column_stack([uv, np.zeros(len(uv))]), faces))
    v = np.vstack([parts[0][0], parts[1][0]])
    f = np.vstack([parts[0][1], parts[1][1] + len(parts[0][0])])
    plates = TriSurface(v, f, edge_mm=25.0)
    with pytest.raises(InputError, match=r"ply X: trimming at the tool's edge splits the ply into 2 pieces "):
        drape_outline(
            plates,
            box(10, 100, 590, 300),
            np.array([100.0, 200, 0]),
            np.array([1.0, 0, 0]),
            S,
            np.array([100.0, 200]),
            where="ply X",
            trim=True,
        )


def test_seed_curve_away_from_the_seed_is_refused(holed_plate):
    line = np.array([[0.0, 200, 0], [600, 200, 0]])
    with pytest.raises(InputError, match=r"ply X: the seed curve passes 100.0 mm from the seed point"):
        drape_outline(
            holed_plate,
            box(0, 0, 100, 100),
            np.array([100.0, 100, 0]),
            np.array([1.0, 0, 0]),
            S,
            where="ply X",
            seed_curve=line,
        )


def test_plybook_drape_ply_trimmed_at_the_tool_edge(tmp_path):
    """The CLI case as a plybook ply: the 800 x 300 outline on the 600 mm plate keeps 600 x 300 mm."""
    import json

    from plyteam.core.inputs.plybook import load_plybook

    _plate_obj(tmp_path / "plate.obj")
    drape = {
        "seed_mm": [300, 150, 0],
        "direction": [1, 0, 0],
        "outline": [[0, 0], [800, 0], [800, 300], [0, 300]],
        "seed_uv": [300, 150],
        "seed_curve_mm": [[0, 150, 0], [600, 150, 0]],
    }
    doc = {
        "format": "plyteam.plybook/1",
        "units": "mm",
        "materials": {"fabric": {"class": "woven", "areal_weight_gsm": 300}},
        "tool": {"mesh": "plate.obj"},
        "plies": [{"id": "A", "sequence": 1, "material": "fabric", "thickness_mm": 0.3, "drape": drape}],
    }
    (tmp_path / "plybook.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="ply A.*the ply does not fit on the tool"):
        load_plybook(tmp_path / "plybook.json")
    doc["plies"][0]["drape"]["trim"] = True
    (tmp_path / "plybook.json").write_text(json.dumps(doc))
    (ply,) = load_plybook(tmp_path / "plybook.json").plies
    assert ply.outline.area == pytest.approx(600 * 300, rel=1e-6)
    assert ply.outline.bounds == pytest.approx((0, 0, 600, 300), abs=1e-3)
    assert ply.vertices[:, 0].max() <= 600.0 + 1e-3
