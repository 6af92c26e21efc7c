"""Generated plybooks on every tool shape: they load, every ply has a gripper option, the drapes are
isometric images of their flat patterns lying on the analytic tool surface at their stack lift, and a
plan of each passes its checks.

The surfaces are written out here again from their parameters in the plybook (``generator``), so the
geometry is checked against the analytic mould, not against the generator's own map.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from plyteam.core.analysis.analyze import analyze
from plyteam.core.geometry.tool_shapes import HalfCone, ToolShape
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook
from plyteam.core.synthetic.books import write_synthetic_plybook

SHAPES = list(ToolShape)
NEW_SHAPES = [s for s in ToolShape if s is not ToolShape.HALF_CYLINDER]


def surface_distance(doc: dict, pts: np.ndarray) -> np.ndarray:
    """Signed distance (mm, + outward) of world points from the book's analytic tool surface."""
    gen = doc.get("generator")
    if gen is None:  # the legacy half cylinder: its parametric shape
        sh = doc["tool"]["shape"]
        o = np.asarray(sh["origin_mm"])
        return np.hypot(pts[:, 1] - o[1], pts[:, 2] - o[2]) - sh["radius_mm"]
    s = gen["surface"]
    if gen["tool"] == "plate":
        return pts[:, 2] - s["z_mm"]
    if gen["tool"] == "quarter-cylinder":
        y0, z0 = s["axis_mm"]
        theta = np.arctan2(pts[:, 1] - y0, pts[:, 2] - z0)
        assert np.all((theta > -1e-3) & (theta < np.pi / 2 + 1e-3)), "off the quarter arc"
        return np.hypot(pts[:, 1] - y0, pts[:, 2] - z0) - s["radius_mm"]
    assert gen["tool"] == "half-cone"
    a = np.radians(s["half_angle_deg"])
    apex = np.array([-s["r0_mm"] / np.sin(a), 0.0, s["crown_z_mm"]])
    axis = np.array([np.cos(a), 0.0, -np.sin(a)])
    w = pts - apex
    along = w @ axis
    r = np.linalg.norm(w - along[:, None] * axis, axis=1)
    return r * np.cos(a) - along * np.sin(a)  # from the generator line in the (along, r) half-plane


def radius_of_curvature(doc: dict) -> float:
    gen = doc.get("generator")
    if gen is None:
        return doc["tool"]["shape"]["radius_mm"]
    return {"plate": np.inf, "quarter-cylinder": gen["surface"].get("radius_mm", np.inf)}.get(
        gen["tool"], gen["surface"].get("r0_mm", np.inf)
    )


@pytest.fixture(scope="module", params=SHAPES, ids=lambda s: s.value)
def book30(request, tmp_path_factory):
    shape = request.param
    path = write_synthetic_plybook(30, tmp_path_factory.mktemp(shape.value), seed=7, shape=shape)
    book = load_plybook(path)
    return shape, json.loads(path.read_text()), book, analyze(book, load_cell(book.default_cell))


@pytest.mark.slow
def test_every_ply_has_an_option_and_they_stack(book30):
    shape, _doc, book, result = book30
    assert len(book.plies) == 30 and result.feasibility.ok
    assert all(len(p.gripper_options) >= 1 for p in result.plies)
    kinds = {o.kind for p in result.plies for o in p.gripper_options}
    assert {"single", "team"} <= kinds  # small plies for one gripper and long ones for the team
    assert any(all(o.kind == "team" for o in p.gripper_options) for p in result.plies)
    assert len(result.dependencies) >= 15  # plies overlap a few levels deep
    assert max(result.graph.levels().values()) >= 2


def test_drapes_are_isometric_images_of_the_flat_patterns(book30):
    shape, doc, book, _r = book30
    worst = 0.0
    for p in book.plies:
        e = np.vstack([p.faces[:, [0, 1]], p.faces[:, [1, 2]], p.faces[:, [2, 0]]])
        flat = np.linalg.norm(p.uv[e[:, 0]] - p.uv[e[:, 1]], axis=1)
        draped = np.linalg.norm(p.vertices[e[:, 0]] - p.vertices[e[:, 1]], axis=1)
        strain = np.abs(draped / flat - 1)
        if shape is ToolShape.HALF_CYLINDER:  # the legacy map keeps the hoop arc of the bare mould,
            lift = np.abs(surface_distance(doc, p.vertices)).max()  # so a lifted ply stretches by h / R
            assert strain.max() <= 1e-3 + lift / radius_of_curvature(doc), p.id
        else:
            worst = max(worst, float(strain.max()))
    assert worst <= 1e-3


def unrolled(doc: dict, pts: np.ndarray) -> np.ndarray:
    """Developed coordinates of world points, projected onto the analytic mould along its normals."""
    gen = doc.get("generator")
    if gen is None or gen["tool"] == "quarter-cylinder":
        if gen is None:
            sh = doc["tool"]["shape"]
            y0, z0, radius = sh["origin_mm"][1], sh["origin_mm"][2], sh["radius_mm"]
        else:
            (y0, z0), radius = gen["surface"]["axis_mm"], gen["surface"]["radius_mm"]
        return np.column_stack([pts[:, 0], radius * np.arctan2(pts[:, 1] - y0, pts[:, 2] - z0)])
    s = gen["surface"]
    if gen["tool"] == "plate":
        return pts[:, :2]
    a = np.radians(s["half_angle_deg"])
    apex = np.array([-s["r0_mm"] / np.sin(a), 0.0, s["crown_z_mm"]])
    axis, up = np.array([np.cos(a), 0.0, -np.sin(a)]), np.array([np.sin(a), 0.0, np.cos(a)])
    w = pts - apex
    along = w @ axis
    radial = w - along[:, None] * axis
    rho = along * np.cos(a) + np.linalg.norm(radial, axis=1) * np.sin(a)
    phi = np.arctan2(radial[:, 1], radial @ up) * np.sin(a)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi)])


def test_drapes_lie_on_the_tool_at_their_stack_lift(book30):
    """Each ply's mid-plane lies at one lift over the mould (within 0.1 mm), resting on the highest ply it
    overlaps (or the mould) and never sinking into one it clearly overlaps."""
    from shapely.geometry import Polygon

    _shape, doc, book, _r = book30
    laid: list[tuple[Polygon, float]] = []  # developed footprint, top of the ply
    for p in sorted(book.plies, key=lambda q: q.sequence):
        h = surface_distance(doc, p.vertices)
        lift = float(np.median(h))
        assert np.ptp(h) <= 0.1 and lift >= p.thickness_mm / 2 - 0.1, p.id
        foot = Polygon(unrolled(doc, p.vertices[p.boundary])).buffer(0)
        clear = [t for f, t in laid if f.intersection(foot).area > 500.0]
        touching = [t for f, t in laid if f.buffer(2.0).intersects(foot)]
        assert lift >= max(clear, default=0.0) + p.thickness_mm / 2 - 0.1, p.id
        rests_on = [0.0, *touching]
        assert min(abs(lift - p.thickness_mm / 2 - t) for t in rests_on) <= 0.1, p.id
        laid.append((foot, lift + p.thickness_mm / 2))
    assert max(t for _f, t in laid) >= 3 * 0.26 - 1e-6  # some plies lie three deep


def test_cone_development_is_the_exact_annular_sector():
    cone = HalfCone(length_mm=3000.0, r0_mm=700.0, half_angle_deg=8.0)
    alpha = np.radians(8.0)
    for a in (0.0, 1234.0, 3000.0):
        lo, hi = cone.across(a)
        r = (700.0 / np.sin(alpha) + a) * np.sin(alpha)
        assert hi - lo == pytest.approx(np.pi * r, rel=1e-12)  # developed arc = the half circumference
        dev = np.array([cone.chart(a, b)[0] for b in np.linspace(lo, hi, 4001)])
        pts, _n = cone.drape(dev, 0.0, dev[0])
        length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
        assert length == pytest.approx(np.pi * r, rel=1e-6)  # mapped: a half circle of radius r in 3D
        assert np.ptp(pts @ [np.cos(alpha), 0, -np.sin(alpha)]) < 1e-6  # in one cross-section plane
    sector = cone.domain()  # annular sector: radii rho0, rho0 + L, opening angle pi sin(alpha)
    rho0 = 700.0 / np.sin(alpha)
    assert sector.area == pytest.approx(np.pi * np.sin(alpha) / 2 * ((rho0 + 3000) ** 2 - rho0**2), rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("shape", NEW_SHAPES, ids=lambda s: s.value)
def test_generate_then_plan_optimal_passes_its_checks(shape, tmp_path):
    cli = [sys.executable, "-m", "plyteam.core"]
    out = tmp_path / "book"
    gen = subprocess.run(
        [*cli, "generate", "--tool", shape.value, "--plies", "40", "--seed", "3", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert gen.returncode == 0, gen.stderr
    plan = tmp_path / "plan.json"
    run = subprocess.run(
        [
            *cli,
            "plan",
            "--no-verify",
            "--no-workspace-model",
            str(out / "plybook.json"),
            "--approach",
            "optimal",
            "--time-limit",
            "10",
            "--out",
            str(plan),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    doc = json.loads(plan.read_text())
    assert len(doc["plies"]) == 40
    assert doc["checks"]["schedule"] == "ok" and doc["checks"]["spatial_conflicts"]["ok"] is True
    assert doc["makespan_s"] < doc["baseline"]["makespan_s"]


@pytest.mark.slow
def test_same_seed_same_book_and_bad_arguments_are_one_line(tmp_path):
    cli = [sys.executable, "-m", "plyteam.core", "generate"]
    a = write_synthetic_plybook(12, tmp_path / "a", seed=5, shape=ToolShape.HALF_CONE)
    b = write_synthetic_plybook(12, tmp_path / "b", seed=5, shape=ToolShape.HALF_CONE)
    assert a.read_text() == b.read_text()
    assert (a.parent / "meshes/S007.obj").read_bytes() == (b.parent / "meshes/S007.obj").read_bytes()
    (tmp_path / "file").write_text("x")
    bad = (
        ["--tool", "cone", "--plies", "5"],
        ["--plies", "0"],
        ["--plies", "x"],
        ["--plies", "5", "--vertices", "5"],
    )
    for args in bad:
        r = subprocess.run([*cli, *args, str(tmp_path / "new")], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
        assert not (tmp_path / "new").exists()
    r = subprocess.run(
        [*cli, "--plies", "5", str(tmp_path / "file")], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "is not a folder" in r.stderr and (tmp_path / "file").read_text() == "x"
