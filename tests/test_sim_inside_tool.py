"""A ply must not end inside the mould, and the report must say so when it does (bpy).

The largest of four plies of a generated plate (``plyteam generate --tool plate``), laid by a test plan. The depth
of the settled cloth below the plate top is computed here from the plate's parameters (the analytic
plane ``z = z_mm`` over ``0..length × ±width/2``), not from the tool mesh the simulation uses.
"""

from __future__ import annotations

import json

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

from plyteam.core.geometry.tool_shapes import Plate, ToolShape  # noqa: E402
from plyteam.core.inputs.plybook import load_plybook  # noqa: E402
from plyteam.core.model.sim_options import SimOptions  # noqa: E402
from plyteam.core.synthetic.books import write_synthetic_plybook  # noqa: E402
from plyteam.plyteam_addon.sim import pipeline  # noqa: E402
from sim_plans import SAMPLE, make_plan  # noqa: E402

pytestmark = pytest.mark.bpy

CLOTH_THICKNESS_MM = 0.26  # the generated prepreg's thickness_mm


@pytest.fixture(scope="module")
def plate_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("plate")
    path = write_synthetic_plybook(4, out / "book", seed=0, shape=ToolShape.PLATE)
    book = load_plybook(path)
    big = max(book.plies, key=lambda p: float(np.ptp(p.uv, axis=0).prod()))
    make_plan(out / "plan.json", [big.id], ["R1"], plybook=path)
    surface = json.loads(path.read_text())["generator"]["surface"]
    return out / "plan.json", big.id, surface


def _depth_below_plate_mm(co: np.ndarray, s: dict) -> np.ndarray:
    """Analytic: how far each point (m) lies below the plate top where it is over the plate (mm)."""
    p = co * 1000
    over = (p[:, 0] >= 0) & (p[:, 0] <= s["length_mm"]) & (np.abs(p[:, 1]) <= s["width_mm"] / 2)
    return np.where(over, np.maximum(0.0, s["z_mm"] - p[:, 2]), 0.0)


def _run(plan, drop_collider: bool):
    info = pipeline.build_scene(plan, SimOptions(few_plies=True, max_plies=1))
    if drop_collider:  # a tool that does not collide (a collision set-up fault): the cloth falls through
        tool = bpy.data.objects[info.cell["tool"]]
        tool.modifiers.remove(tool.modifiers["Collision"])
    pipeline.bake(info)
    return info, pipeline.run_checks(info).to_json()


def test_a_ply_laid_on_a_plate_stays_on_it_and_the_report_measures_it(plate_plan):
    plan, pid, surface = plate_plan
    info, doc = _run(plan, drop_collider=False)
    depth = _depth_below_plate_mm(info.sampler.plies[pid].final, surface)
    tol = doc["acceptance"]["inside_tool_mm"]
    assert depth.max() <= CLOTH_THICKNESS_MM + tol
    p = doc["plies"][pid]
    assert p["inside_tool_mm"] == pytest.approx(depth.max(), abs=0.05)
    assert not any("inside the tool" in r for r in p["reasons"])


def test_a_ply_that_sinks_through_the_mould_is_flagged_with_that_reason(plate_plan):
    plan, pid, surface = plate_plan
    info, doc = _run(plan, drop_collider=True)
    depth = _depth_below_plate_mm(info.sampler.plies[pid].final, surface)
    tol = doc["acceptance"]["inside_tool_mm"]
    assert depth.max() > tol  # the free cloth hangs through the plate from its pressed footprints
    p = doc["plies"][pid]
    assert p["inside_tool_mm"] == pytest.approx(depth.max(), abs=0.05)
    assert p["inside_tool_vertices"] == int(np.sum(depth > tol))
    assert p["verdict"] == "FAIL" and any("ends inside the tool" in r for r in p["reasons"])
    assert doc["ok"] is False


@pytest.mark.parametrize("wound_down", [False, True])
def test_the_collider_of_a_flat_plate_faces_up_however_it_is_wound(wound_down):
    """The 40-ply plate's mesh (m, as the layout loads it) is where the old centroid test flipped."""
    from plyteam.core.geometry.tool_shapes import surface_for
    from plyteam.plyteam_addon.sim.cell_scene import outward_faces

    v, f = surface_for(ToolShape.PLATE, 40).mesh()
    v = np.asarray(v, float) / 1000
    f = f[:, ::-1] if wound_down else f
    v2, f2 = outward_faces(v, f)
    t = v2[f2]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    assert np.all(n[:, 2] > 0)


def test_depth_inside_a_sheet_and_a_solid_against_their_planes():
    """Below a plate sheet is inside, over its rim is not; inside a closed box is the nearest face's depth."""
    from plyteam.plyteam_addon.sim.inside_tool import ToolSide

    v, f = Plate(2000.0).mesh()
    sheet = ToolSide.of(np.asarray(v, float) / 1000, f)
    pts = np.array([[1.0, 0.0, 0.905], [1.0, 0.3, 0.893], [1.0, 1.41, 0.80], [2.05, 0.0, 0.88]])
    assert sheet.depth_inside(pts) == pytest.approx([0.0, 0.007, 0.0, 0.0], abs=1e-6)

    box = np.array([[x, y, z] for z in (0.0, 1.0) for y in (0.0, 1.0) for x in (0.0, 1.0)])
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    tris = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    solid = ToolSide.of(box, tris[:, ::-1])  # wound inward: the working side is still the outside
    inner = np.array([[0.5, 0.5, 0.9], [0.2, 0.5, 0.5], [0.5, 0.5, 1.2]])
    assert solid.depth_inside(inner) == pytest.approx([0.1, 0.2, 0.0], abs=1e-6)


@pytest.fixture(scope="module")
def crown_plan(tmp_path_factory):
    """The sample's P10 gripped as the parallel plan grips it: two pads across the crown, 95 mm from its
    short edges (uv 95 and 805 of 900 mm), laid alone on the semicylinder."""
    out = tmp_path_factory.mktemp("crown")
    make_plan(out / "plan.json", ["P10"], ["R1"], spread=(450 - 95) / 900)
    shape = json.loads(SAMPLE.read_text())["tool"]["shape"]
    return out / "plan.json", shape


def _depth_inside_half_cylinder_mm(co: np.ndarray, s: dict) -> np.ndarray:
    """Analytic: how far each point (m) lies inside the half cylinder (axis along X from its origin)."""
    p = co * 1000 - np.asarray(s["origin_mm"])
    over = (p[:, 0] >= 0) & (p[:, 0] <= s["length_mm"]) & (p[:, 2] >= 0)
    return np.where(over, np.maximum(0.0, s["radius_mm"] - np.hypot(p[:, 1], p[:, 2])), 0.0)


def test_the_cloth_beside_pinned_footprints_stays_on_the_mould(crown_plan):
    """Before the contact impulses acted along the mould's normals (``contact.py``), the first free row
    beside each footprint of this ply went 8-10 mm into the mould in one frame while the pads held it
    (``inside_tool`` 8.4 mm on 10 vertices, measured), and stayed there."""
    plan, shape = crown_plan
    info = pipeline.build_scene(plan, SimOptions(max_plies=1, check_every=4))
    pipeline.bake(info)
    doc = pipeline.run_checks(info).to_json()
    depth = _depth_inside_half_cylinder_mm(info.sampler.plies["P10"].final, shape)
    tol = doc["acceptance"]["inside_tool_mm"]
    # the faceted mould lies up to its sagitta (0.24 mm at 2.5° facets) inside the analytic cylinder
    assert depth.max() <= tol + 0.25
    p = doc["plies"]["P10"]
    assert p["inside_tool_mm"] <= tol and not any("inside the tool" in r for r in p["reasons"])
    assert p["deviation_rms_mm"] < 2.0  # kept on the mould, not pushed off it (measured 0.7 mm)
