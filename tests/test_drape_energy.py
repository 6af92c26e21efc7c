"""The energy-based drape (core/drape/energy.py) against answers worked out by hand or independently.

- Flat plate: the flat square lattice is the only net of zero shear with the seed and its warp
  neighbour fixed; started from a net sheared by 20 degrees (also on the plate, segments of the step),
  the solver must find it.
- Cylinder R 1000 (developable), warp at 30 degrees to the axis: the developed lattice rolled on,
  node (i, j) at developed (a, b) = s (i w + j w_perp) -> (600 + a, R sin(b / R), R cos(b / R)).
- Hemisphere from the pole with the warp and weft along two orthogonal meridians: the continuum
  fishnet (Chebyshev net: fibres of unit speed, angle omega between them) satisfies
  omega_uv = -K sin omega (K = 1 / R^2), and its generators are geodesics iff omega = pi / 2 along them
  (the geodesic curvature of a v = const fibre is -omega_u). Constant Goursat data make the solution
  self-similar, omega = f(zeta), zeta = u v / R^2, with zeta f'' + f' + sin f = 0, f(0) = pi / 2, i.e.
  the shear gamma = zeta - zeta^3 / 18 + O(zeta^5) rad; f is integrated here from that series. The
  45 degree meridian is the diagonal u = v = t, of arc length ds = 2 cos(omega / 2) dt, so a node (n, n)
  lies at polar angle theta(t) = (2 / R) int_0^t cos(f(tau^2 / R^2) / 2) dtau with t = n s; the 0 degree
  meridian is a generator, of zero shear, node n at polar angle n 2 asin(s / 2R) (chords of the step).
  By the net's four mirror symmetries, this symmetric ply's least-energy net is the geodesic one too.
- An off-centre ply on a sphere, against an independent optimiser: the net built on the exact sphere
  from its generators (each generator node's turning angle off the great circle, and the first
  segments' directions at the seed, 13 numbers), every other node closing its cell by three-sphere
  intersection, the same weighted energy minimised by BFGS.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from plyteam.core.base.errors import InputError
from plyteam.core.drape import energy
from plyteam.core.drape.net import build_net, drape_boundary, drape_outline
from plyteam.core.geometry.meshing import triangulate_polygon
from plyteam.core.geometry.surface import TriSurface
from scipy.integrate import cumulative_trapezoid, solve_ivp
from scipy.optimize import minimize
from shapely.geometry import box
from test_drape_trim import cylinder_mesh  # tests/ is on sys.path (conftest.py)


@pytest.fixture(scope="module")
def plate():
    uv, faces = triangulate_polygon(box(-300, -300, 300, 300), 2000)
    return TriSurface(np.column_stack([uv, np.zeros(len(uv))]), faces, edge_mm=25.0)


def _lattice_error(net, s: float) -> float:
    i, j = np.meshgrid(
        np.arange(net.xyz.shape[0]) - net.i0, np.arange(net.xyz.shape[1]) - net.j0, indexing="ij"
    )
    want = np.stack([s * i, s * j, 0 * i], axis=2)
    ok = np.all(np.isfinite(net.xyz), axis=2)
    return float(np.abs(net.xyz[ok] - want[ok]).max())


def test_energy_drape_of_a_flat_plate_is_the_flat_net(plate):
    d = drape_outline(
        plate, box(-100, -80, 120, 90), np.zeros(3), np.array([1.0, 0, 0]), 10.0, np.zeros(2), method="energy"
    )
    assert d.relaxation is not None and d.relaxation.energy < 1e-20
    assert _lattice_error(d.net, 10.0) < 1e-9
    assert d.max_shear_deg < 1e-6
    assert np.nanmax(np.abs(d.net.node_shear_deg())) < 1e-6
    assert np.abs(d.vertices[:, :2] - d.uv).max() < 1e-9  # the flat pattern lies on the plate as it is


def test_a_sheared_net_on_a_plate_relaxes_to_the_square_lattice(plate):
    """Every node of the start is on the plate and every segment 10 mm long, sheared by 20 degrees
    (weft along (sin 20, cos 20)): the least-energy net is the square lattice (zero shear)."""
    s, g = 10.0, np.radians(20.0)
    net = build_net(
        plate, np.zeros(3), np.array([1.0, 0, 0]), s, (-12, 12), (-12, 12), np.zeros(2), np.array([1.0, 0])
    )
    i, j = np.meshgrid(np.arange(-12, 13), np.arange(-12, 13), indexing="ij")
    sheared = np.stack([s * i + s * j * np.sin(g), s * j * np.cos(g), 0.0 * i], axis=2)
    from dataclasses import replace

    out, info = energy.relax(plate, replace(net, xyz=sheared), box(-100, -100, 100, 100), "test")
    assert info.energy_start > 40  # 400 cells of 20 degrees: 400 (0.349)^2 = 48.7, and the ring
    assert info.energy < 1e-16
    assert _lattice_error(out, s) < 1e-6
    assert info.max_length_error_mm < 1e-5 and info.max_off_tool_mm < 1e-6


@pytest.mark.slow
def test_energy_drape_of_a_cylinder_is_the_developed_net():
    R, s = 1000.0, 10.0
    cyl = TriSurface(*cylinder_mesh(), edge_mm=25.0)
    a30 = np.radians(30.0)
    d = drape_outline(
        cyl,
        box(-200, -150, 200, 150),
        np.array([600.0, 0, R]),
        np.array([np.cos(a30), np.sin(a30), 0]),
        s,
        np.zeros(2),
        method="energy",
    )
    net = d.net
    ok = np.all(np.isfinite(net.xyz), axis=2)
    i, j = np.nonzero(ok)
    w = np.array([np.cos(a30), np.sin(a30)])
    dev = s * ((i - net.i0)[:, None] * w + (j - net.j0)[:, None] * np.array([-w[1], w[0]]))
    want = np.column_stack([600.0 + dev[:, 0], R * np.sin(dev[:, 1] / R), R * np.cos(dev[:, 1] / R)])
    assert len(i) > 1200
    assert np.abs(net.xyz[i, j] - want).max() < 0.05
    assert d.max_shear_deg < 0.05 and np.nanmax(np.abs(net.node_shear_deg())) < 0.05
    assert d.relaxation.energy <= d.relaxation.energy_start < 1e-5


def _chebyshev_diagonal(t: np.ndarray, R: float) -> tuple[np.ndarray, np.ndarray]:
    """Shear (deg) and polar angle (deg) of the continuum fishnet's diagonal point u = v = t."""
    z0, zmax = 1e-4, (t.max() / R) ** 2 * 1.001
    sol = solve_ivp(
        lambda z, y: [y[1] / z, -np.sin(y[0])],  # y = (f, zeta f')
        (z0, zmax),
        [np.pi / 2 - z0 + z0**3 / 18, -z0 + z0**3 / 6],
        rtol=1e-11,
        atol=1e-13,
        dense_output=True,
    )

    def f(tau):
        z = (np.asarray(tau) / R) ** 2
        return np.where(z < z0, np.pi / 2 - z + z**3 / 18, sol.sol(np.maximum(z, z0))[0])

    tt = np.linspace(0.0, t.max(), 20001)
    theta = np.interp(t, tt, cumulative_trapezoid(2 * np.cos(f(tt) / 2) / R, tt, initial=0.0))
    return np.degrees(np.pi / 2 - f(t)), np.degrees(theta)


def test_chebyshev_reference_matches_its_series():
    """The integrated reference against its own series at small zeta (gamma = zeta - zeta^3/18)."""
    t = np.array([50.0, 100.0, 150.0])
    g, _th = _chebyshev_diagonal(t, 500.0)
    z = (t / 500.0) ** 2
    assert g == pytest.approx(np.degrees(z - z**3 / 18), abs=2e-4)


HEMI_R, HEMI_S, HEMI_HALF = 500.0, 25.0, 450.0
#: shear tolerance along the published lines (deg): the discrete net approximates the continuum one to
#: O((s / R)^2) = 0.0025 relative (0.11 deg at the 45 deg shear of the 45 deg line's end), the faceted
#: sphere (8.6 mm edges, 0.02 mm sagitta) adds less; measured 0.03 (geodesic) and 0.12 (energy, in the
#: seed's cells, which the least-energy net shears by 0.1 deg where the geodesic does not)
HEMI_SHEAR_TOL = 0.25
HEMI_THETA_TOL = 0.05  # polar angle of a node, deg (measured 0.01-0.02)
#: azimuth of the diagonal's nodes (deg): the least-energy net turns about the pole by 0.22 deg (measured)
#: for 2e-5 of its energy, a turn the energy hardly sees (the seed's cells take it) and the faceting decides
HEMI_AZIMUTH_TOL = {"geodesic": 0.05, "energy": 0.3}


@pytest.fixture(scope="module")
def sphere():
    m = trimesh.creation.icosphere(subdivisions=6, radius=HEMI_R)
    return TriSurface(np.asarray(m.vertices), np.asarray(m.faces))


@pytest.mark.slow
@pytest.mark.parametrize("method", ["geodesic", "energy"])
def test_hemisphere_matches_the_fishnet_closed_form_along_0_and_45_degrees(sphere, method):
    d = drape_outline(
        sphere,
        box(-HEMI_HALF, -HEMI_HALF, HEMI_HALF, HEMI_HALF),
        np.array([0, 0, HEMI_R]),
        np.array([1.0, 0, 0]),
        HEMI_S,
        np.zeros(2),
        method=method,
    )
    net, shear = d.net, d.net.node_shear_deg()
    n = np.arange(int(HEMI_HALF / HEMI_S) + 1)
    gamma, theta = _chebyshev_diagonal(n * HEMI_S, HEMI_R)
    assert gamma[-1] == pytest.approx(44.79, abs=0.01)  # at the ply's corner, 81.4 deg from the pole
    for si, sj in ((1, 1), (-1, 1), (-1, -1), (1, -1)):  # the 45 degree meridians
        nodes = net.xyz[net.i0 + si * n, net.j0 + sj * n]
        polar = np.degrees(np.arccos(nodes[:, 2] / np.linalg.norm(nodes, axis=1)))
        assert np.abs(np.abs(shear[net.i0 + si * n, net.j0 + sj * n]) - gamma).max() < HEMI_SHEAR_TOL
        assert np.abs(polar - theta).max() < HEMI_THETA_TOL
        azimuth = np.degrees(np.arctan2(nodes[1:, 1], nodes[1:, 0]))
        assert np.abs(azimuth - np.degrees(np.arctan2(sj, si))).max() < HEMI_AZIMUTH_TOL[method]
    for k in range(4):  # the 0 degree meridian and its mirror images: generators, no shear
        di, dj = [(1, 0), (0, 1), (-1, 0), (0, -1)][k]
        nodes = net.xyz[net.i0 + di * n, net.j0 + dj * n]
        polar = np.degrees(np.arccos(nodes[:, 2] / np.linalg.norm(nodes, axis=1)))
        assert np.abs(shear[net.i0 + di * n, net.j0 + dj * n]).max() < HEMI_SHEAR_TOL
        assert np.abs(polar - n * np.degrees(2 * np.arcsin(HEMI_S / (2 * HEMI_R)))).max() < HEMI_THETA_TOL
    if method == "energy":  # the symmetric ply's least-energy net is the geodesic one
        assert d.relaxation.energy <= d.relaxation.energy_start
        assert d.relaxation.energy == pytest.approx(d.relaxation.energy_start, rel=1e-3)


# --- an off-centre ply on a sphere against an independent optimiser --------------------------------

OFF_R, OFF_S = 500.0, 50.0
OFF_SEED = np.array([OFF_R * np.sin(np.radians(20.0)), 0.0, OFF_R * np.cos(np.radians(20.0))])
OFF_PLY = box(-50, -50, 300, 100)  # flat mm; the seed at (0, 0): cells -1..5 x -1..1 of the ply
I_NODES, J_NODES = np.arange(-2, 8), np.arange(-2, 4)  # nodes of the cells touching it


def _rotate(t, n, phi):
    return t * np.cos(phi) + np.cross(n, t) * np.sin(phi)


def _arm(p, t, phis, s, R):
    """Nodes along a generator from ``p`` (tangent ``t``): at each node the tangent turns by phi about
    the normal, then the next node is one chord ``s`` along the great circle."""
    beta = 2 * np.arcsin(s / (2 * R))
    out = []
    for phi in phis:
        t = _rotate(t, p / R, phi)
        q = p * np.cos(beta) + R * t * np.sin(beta)
        t = t * np.cos(beta) - p / R * np.sin(beta)
        p = q
        out.append(q)
    return out


def _sphere_net(params, R=OFF_R, s=OFF_S):
    """The net on the exact sphere from its 13 generator parameters (all zero: geodesic generators)."""
    n0 = OFF_SEED / R
    t0 = np.array([0.0, 1.0, 0.0])
    e0 = np.cross(n0, t0)
    x = {(0, 0): OFF_SEED}
    beta = 2 * np.arcsin(s / (2 * R))
    x[(1, 0)] = OFF_SEED * np.cos(beta) + R * t0 * np.sin(beta)  # fixed, as in the code
    t1 = t0 * np.cos(beta) - n0 * np.sin(beta)
    arms = [
        ((1, 0), x[(1, 0)], t1, params[0:6], (1, 0)),
        ((0, 0), OFF_SEED, -t0, params[6:8], (-1, 0)),
        ((0, 0), OFF_SEED, e0, params[8:11], (0, 1)),
        ((0, 0), OFF_SEED, -e0, params[11:13], (0, -1)),
    ]
    for start, p, t, phis, (di, dj) in arms:
        for k, q in enumerate(_arm(p, t, phis, s, R), 1):
            x[(start[0] + k * di, start[1] + k * dj)] = q
    h = (2 * R * R - s * s) / 2
    order = sorted(
        [(i, j) for i in I_NODES for j in J_NODES if i != 0 and j != 0], key=lambda q: abs(q[0]) + abs(q[1])
    )
    for i, j in order:
        si, sj = np.sign(i), np.sign(j)
        a, b, c = x[(i - si, j)], x[(i, j - sj)], x[(i - si, j - sj)]
        alpha = h / (R * R + a @ b)
        m = alpha * (a + b)
        axb = np.cross(a, b)
        g = np.sqrt(max(R * R - m @ m, 0.0)) / np.linalg.norm(axb)
        cand = [m + g * axb, m - g * axb]
        x[(i, j)] = max(cand, key=lambda q: np.linalg.norm(q - c))
    return np.array([[x[(i, j)] for j in J_NODES] for i in I_NODES])


def _weighted_energy(X):
    e1 = X[1:, :-1] - X[:-1, :-1] + X[1:, 1:] - X[:-1, 1:]
    e2 = X[:-1, 1:] - X[:-1, :-1] + X[1:, 1:] - X[1:, :-1]
    c = np.sum(e1 * e2, 2) / np.linalg.norm(e1, axis=2) / np.linalg.norm(e2, axis=2)
    a, b = np.meshgrid(I_NODES[:-1], J_NODES[:-1], indexing="ij")  # cell (a, b): flat [a s, (a+1) s] x ...
    inside = (a * OFF_S >= -50) & ((a + 1) * OFF_S <= 300) & (b * OFF_S >= -50) & ((b + 1) * OFF_S <= 100)
    w = np.where(inside, 1.0, energy.MIN_WEIGHT)
    return float(np.sum(w * np.arcsin(c) ** 2))


@pytest.mark.slow
def test_off_centre_ply_on_a_sphere_matches_an_independent_optimiser():
    m = trimesh.creation.icosphere(subdivisions=6, radius=OFF_R)
    surf = TriSurface(np.asarray(m.vertices), np.asarray(m.faces)[m.triangles_center[:, 2] > 0])
    d = drape_outline(surf, OFF_PLY, OFF_SEED, np.array([0, 1.0, 0]), OFF_S, np.zeros(2), method="energy")
    ours = d.net.xyz[
        d.net.i0 + I_NODES[0] : d.net.i0 + I_NODES[-1] + 1, d.net.j0 + J_NODES[0] : d.net.j0 + J_NODES[-1] + 1
    ]
    assert np.all(np.isfinite(ours))
    geodesic = _sphere_net(np.zeros(13))
    # the start: the geodesic net on the faceted sphere drifts 0.29 mm from the exact great circles
    # (measured), which changes its energy by 2.6 %; the minimum, a stationary point, is far less sensitive
    assert _weighted_energy(geodesic) == pytest.approx(d.relaxation.energy_start, rel=0.05)
    res = minimize(
        lambda q: _weighted_energy(_sphere_net(q)), np.zeros(13), method="BFGS", options={"gtol": 1e-6}
    )
    ref = _sphere_net(res.x)
    assert res.fun < 0.5 * _weighted_energy(geodesic)  # a real relaxation: 0.0203 -> 0.0056 rad^2
    assert d.relaxation.energy == pytest.approx(res.fun, rel=0.01)
    assert np.abs(ours - ref).max() < 0.2  # mm: the faceted sphere (0.02 mm sagitta) against the exact one
    assert np.abs(ours - geodesic).max() > 3.0  # and the nodes did move


def test_energy_drape_refuses_trim_and_seed_curves(plate):
    with pytest.raises(InputError, match="the energy drape chooses the fibre paths itself"):
        drape_outline(
            plate, box(0, 0, 50, 50), np.zeros(3), np.array([1.0, 0, 0]), 10.0, method="energy", trim=True
        )
    with pytest.raises(InputError, match="drape method must be one of geodesic, energy, not 'fea'"):
        drape_outline(plate, box(0, 0, 50, 50), np.zeros(3), np.array([1.0, 0, 0]), 10.0, method="fea")


def test_plybook_drape_method_is_validated(tmp_path):
    from plyteam.core.drape.spec import drape_ply
    from plyteam.core.inputs.frames import IDENTITY

    surface = TriSurface(np.array([[-600, -600, 0], [600, -600, 0], [0, 600, 0.0]]), np.array([[0, 1, 2]]))
    d = {
        "seed_mm": [0, 0, 0],
        "direction": [1, 0, 0],
        "outline": [[-50, -50], [50, -50], [50, 50], [-50, 50]],
    }
    with pytest.raises(
        InputError, match=r"ply P1: drape: 'method' must be one of geodesic, energy, not 'min'"
    ):
        drape_ply({**d, "method": "min"}, surface, tmp_path, 1.0, IDENTITY, "ply P1")
    with pytest.raises(InputError, match=r"ply P1: drape .method. energy .* takes no .trim."):
        drape_ply({**d, "method": "energy", "trim": True}, surface, tmp_path, 1.0, IDENTITY, "ply P1")
    out = drape_ply({**d, "method": "energy"}, surface, tmp_path, 1.0, IDENTITY, "ply P1")
    assert out.relaxation is not None and out.relaxation.energy < 1e-20 and out.max_shear_deg < 1e-6


@pytest.mark.slow
def test_cli_drape_method_energy_writes_nodes_with_shear_and_locking(tmp_path, capsys):
    """A 200 x 120 mm outline on a sphere R 300 from the pole, 10 mm step: woven (40 deg) locks nowhere,
    a 2 deg locking angle flags the nodes sheared beyond it (their count from the CSV's own shears)."""
    from plyteam.core.cli.main import main
    from plyteam.core.geometry.meshing import write_obj
    from test_drape_trim import _dxf

    m = trimesh.creation.icosphere(subdivisions=5, radius=300.0)
    faces = np.asarray(m.faces)[m.triangles_center[:, 2] > 0]
    write_obj(tmp_path / "dome.obj", np.asarray(m.vertices), faces, np.zeros((len(m.vertices), 2)))
    _dxf(tmp_path / "ply.dxf", [(-100, -60), (100, -60), (100, 60), (-100, 60)])
    args = ["drape", str(tmp_path / "dome.obj"), str(tmp_path / "ply.dxf"), "--seed", "0", "0", "300"]
    args += ["--direction", "1", "0", "0", "--seed-uv", "0", "0", "--out", str(tmp_path / "ply.obj")]
    args += ["--method", "energy", "--nodes", str(tmp_path / "nodes.csv"), "--locking-angle", "2"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "energy drape: shear energy" in out
    rows = (tmp_path / "nodes.csv").read_text().splitlines()[1:]
    cols = [r.split(",") for r in rows]
    shear = np.array([float(c[8]) for c in cols])
    locked = np.array([int(c[9]) for c in cols])
    assert len(rows) == 23 * 15  # the nodes of the 20 x 12 cells and the ring of cells touching them
    assert locked.sum() == int((np.abs(shear) > 2.0).sum()) > 0
    assert f"locked (shear > 2 deg) {locked.sum()}" in out
    z = np.array([[float(c[4]), float(c[5]), float(c[6])] for c in cols])
    assert np.abs(np.linalg.norm(z, axis=1) - 300.0).max() < 0.1  # on the sphere
    with pytest.raises(SystemExit) as e:  # argparse refuses an unknown method
        main([*args, "--method", "kinematic"])
    assert e.value.code == 2


@pytest.mark.slow
def test_energy_drape_of_a_boundary_curve_gives_the_developed_flat_pattern():
    """The corners of the developed rectangle x 300..900, arc -200..200 on the cylinder R 1000 as a
    boundary curve on the tool: the least-energy net is the developed lattice, so the flat pattern it
    implies is the 600 x 400 rectangle about the seed (flat (0, 0) at its centre)."""
    from plyteam.core.drape.net import drape_boundary
    from plyteam.core.geometry.meshing import outline_loops

    R = 1000.0
    cyl = TriSurface(*cylinder_mesh(), edge_mm=25.0)
    corners = np.array([[300, -200], [900, -200], [900, 200], [300, 200]], float)
    pts = np.column_stack([corners[:, 0], R * np.sin(corners[:, 1] / R), R * np.cos(corners[:, 1] / R)])
    d = drape_boundary(cyl, pts, np.array([600.0, 0, R]), np.array([1.0, 0, 0]), 20.0, method="energy")
    assert d.relaxation is not None and d.relaxation.energy < 1e-5
    assert d.flat.area == pytest.approx(600 * 400, rel=0.003)
    assert d.flat.bounds == pytest.approx((-300, -200, 300, 200), abs=1.0)
    out, _l, _h = outline_loops(d.uv, d.faces)
    assert out.area == pytest.approx(600 * 400, rel=0.003)
    assert d.max_shear_deg < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("method", ["geodesic", "energy"])
def test_flat_pattern_of_a_polar_cap_matches_the_fishnet_closed_form(sphere, method):
    """The cut shape of a cap (the circle 60 degrees from the pole, as a boundary curve on the tool):
    along a generator its flat radius is the arc in steps of the chord, u = s theta / (2 asin(s / 2R));
    along the 45 degree meridian the net reaches the circle at u = v = t*, theta(t*) = 60 degrees, so the
    flat pattern is a rounded square, sqrt 2 t* = 488 mm on the diagonal against 524 mm on the axes.
    Tolerance 1.5 mm: the net's 0.02 degree polar error (0.2 mm of arc) times the flat-to-arc ratio,
    and the boundary polyline's 1 degree chords (0.1 mm sagitta)."""
    theta_b = np.radians(60.0)
    az = np.radians(np.arange(0.0, 360.0, 1.0))
    ring = HEMI_R * np.column_stack(
        [np.sin(theta_b) * np.cos(az), np.sin(theta_b) * np.sin(az), np.full(len(az), np.cos(theta_b))]
    )
    d = drape_boundary(sphere, ring, np.array([0, 0, HEMI_R]), np.array([1.0, 0, 0]), HEMI_S, method=method)
    t = np.linspace(300.0, 400.0, 2001)
    _g, theta = _chebyshev_diagonal(t, HEMI_R)
    t_star = float(np.interp(60.0, theta, t))
    assert 340 < t_star < 350
    u_axis = HEMI_S * theta_b / (2 * np.arcsin(HEMI_S / (2 * HEMI_R)))
    from shapely.geometry import LineString

    for k in range(8):  # the axes and the diagonals
        a = np.radians(45.0 * k)
        ray = LineString([(0, 0), (1000 * np.cos(a), 1000 * np.sin(a))])
        hit = d.flat.exterior.intersection(ray)
        r = float(np.hypot(hit.x, hit.y))
        want = u_axis if k % 2 == 0 else np.sqrt(2) * t_star
        assert r == pytest.approx(want, abs=1.5), (k, r, want)
