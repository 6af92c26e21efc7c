"""Open, single-sided moulds (CAD exports: no thickness, open rims, flipped or mixed normals) stop the
cloth as a solid mould does (bpy).

Checked against the analytic female trough, a circle of radius ``R`` about (y 0, z Z0 + R) along X
(its working side the inside of the circle): a point at distance ``d`` from the axis lies ``d - R`` behind
it. The tools are read from STL files as a plybook's tool is (``plybook._load_tool``, trimesh, a triangle
soup with no shared vertices), not built in the scene's own frame.
"""

from __future__ import annotations

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

from calibration import SETTLE_DRAG, _object, _step, strip  # noqa: E402
from plyteam.core.geometry.surface import TriSurface  # noqa: E402
from plyteam.core.inputs.plybook import _load_tool  # noqa: E402
from plyteam.core.motion import cloth  # noqa: E402
from plyteam.plyteam_addon.sim import contact, plies  # noqa: E402
from plyteam.plyteam_addon.sim.cell_scene import mesh_object, outward_faces  # noqa: E402

pytestmark = pytest.mark.bpy

R, Z0 = 1.5, 0.9  # the trough's radius and the height of its bottom line (m)


def trough_mm(winding: str, half_len: float = 0.35, half_arc: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    """The trough as a grid (mm): 50 mm along X, 25 mm across; wound into the trough, reversed, or mixed."""
    xs = np.linspace(-half_len, half_len, int(round(2 * half_len / 0.05)) + 1)
    bs = np.linspace(-half_arc, half_arc, int(round(2 * half_arc / 0.025)) + 1)
    a, b = np.meshgrid(xs, bs, indexing="ij")
    v = np.column_stack([a.ravel(), R * np.sin(b.ravel() / R), Z0 + R * (1 - np.cos(b.ravel() / R))])
    idx = np.arange(v.shape[0]).reshape(len(xs), len(bs))
    p, q, r, s = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.vstack([np.column_stack([p, q, r]), np.column_stack([p, r, s])])  # normals into the trough
    if winding == "flipped":
        f = f[:, ::-1]
    elif winding == "mixed":
        m = np.random.default_rng(1).random(len(f)) < 0.5
        f[m] = f[m][:, ::-1]
    return v * 1000.0, f


def stl_tool(tmp_path, winding: str) -> tuple[np.ndarray, np.ndarray]:
    """The trough written as an STL and read back as the plybook reads its tool (mm)."""
    import trimesh

    v, f = trough_mm(winding)
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "tool.stl")
    tool = _load_tool({"mesh": "tool.stl"}, tmp_path, 1.0, "plybook.json")
    assert len(tool.vertices) == 3 * len(f)  # a soup: STL shares no vertices
    return tool.vertices, tool.faces


def behind_mm(co: np.ndarray) -> np.ndarray:
    """Analytic depth (mm) of points (m) behind the trough's working side."""
    return np.maximum(0.0, (np.hypot(co[:, 1], co[:, 2] - Z0 - R) - R) * 1000.0)


def drop_on(verts_mm: np.ndarray, faces: np.ndarray, orient: bool = True) -> np.ndarray:
    """A 500 x 300 mm ply let go 50 mm over the trough's bottom, across it, settles (2 s); the tool is a
    collider as the cell's (``contact.add_contact_surface``), oriented by the analysis' rule unless not."""
    v, f = strip(0.5, 0.3, 0.02, -0.25)
    v = np.column_stack([v[:, 1], v[:, 0], np.full(len(v), Z0 + 0.05)])
    scene, ob = _object(v, f, np.zeros(len(v), bool))
    tv, tf = outward_faces(verts_mm / 1000.0, faces) if orient else (verts_mm / 1000.0, faces)
    mould = mesh_object("mould", tv, tf, scene.collection)
    contact.add_contact_surface(mould, contact.TOOL_OUTER_M, 0.0)
    frames = 20
    p = cloth.cloth_params(v, f, 300.0, 55.0, 0.5, 2.0 / frames, step_s=cloth.STEP_S, air_drag=SETTLE_DRAG)
    mod = ob.modifiers.new("cloth", "CLOTH")
    cloth.apply(mod.settings, p)
    cs = mod.collision_settings
    cs.use_collision, cs.distance_min = True, contact.cloth_distance(0.25e-3)
    cs.collision_quality = contact.LANDING_COLLISION_ITERATIONS
    return _step(scene, ob, mod, frames)


@pytest.mark.slow
@pytest.mark.parametrize("winding", ["flipped", "mixed"])
def test_a_ply_dropped_on_an_open_stl_trough_rests_on_it_whatever_its_normals(tmp_path, winding):
    co = drop_on(*stl_tool(tmp_path, winding))
    depth = behind_mm(co)
    assert int((depth > 1.0).sum()) == 0
    height = -(np.hypot(co[:, 1], co[:, 2] - Z0 - R) - R) * 1000.0
    # resting on it (mid-surface 0.125 mm over the mould; the faceted mould lies up to 0.2 mm inside
    # the circle at 25 mm facets), not caught above it
    assert np.median(height) == pytest.approx(0.125, abs=0.5)


@pytest.mark.slow
def test_the_collider_is_single_sided_so_the_side_is_what_stops_the_ply(tmp_path):
    """The control: the reversed STL made a collider as read (normals out of the trough) lets the ply
    fall through: a side taken from the file's normals is what sinks plies, so the test above can fail."""
    co = drop_on(*stl_tool(tmp_path, "flipped"), orient=False)
    assert int((behind_mm(co) > 1.0).sum()) == len(co)


def _pad_on_trough(length: float = 0.6, width: float = 0.15):
    """A snake pad's footprint points (the flat pad, 10 mm grid) and its drop frame at the trough's bottom,
    its length across the trough (Y), normal up (into the trough)."""
    u, w = np.meshgrid(np.linspace(-length / 2, length / 2, 61), np.linspace(-width / 2, width / 2, 16))
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2] = [0, 1, 0], [-1, 0, 0], [0, 0, 1]
    frame[:3, 3] = [0.0, 0.0, Z0]
    flat = np.column_stack([-w.ravel(), u.ravel(), np.full(u.size, Z0)])
    return flat, frame


@pytest.mark.parametrize("winding", ["flipped", "mixed"])
def test_a_snake_pressed_into_a_female_mould_curls_towards_it(tmp_path, winding):
    """The plan's bend radius is unsigned; the pad curls to the mould's side. Curled away from the normal
    (as on a male mould, before), a 600 mm snake bent to R 1.5 m at the trough's bottom puts its ends at
    (R sin t, -R (1 - cos t)) from the bottom, t = 0.3 m / R, i.e. |(R sin t, 2 R - R cos t)| - R = 58.7 mm
    behind the trough (by hand; 59.8 mm below it); curled towards it, on it."""
    v, f = stl_tool(tmp_path, winding)
    tool = TriSurface(v / 1000.0, f)  # the side comes from the tool's shape, not its winding
    flat, frame = _pad_on_trough()
    kappa = plies.pad_curvature(R * 1000.0, frame, 0.6, tool)
    assert kappa == pytest.approx(-1.0 / R)
    bent = plies.snake_bend(flat, frame, kappa)
    assert behind_mm(bent).max() < 1e-6
    assert np.abs(np.hypot(bent[:, 1], bent[:, 2] - Z0 - R) - R).max() < 1e-6  # on the circle
    away = plies.snake_bend(flat, frame, -kappa)
    t = 0.3 / R
    assert behind_mm(away).max() == pytest.approx(
        1000.0 * (np.hypot(R * np.sin(t), 2 * R - R * np.cos(t)) - R), abs=0.05
    )


def test_a_snake_on_a_male_mould_still_curls_away_from_the_normal():
    """A half cylinder of R 0.5 m (the sample's kind): the pad at its crown across the axis curls away."""
    n = 73
    phi = np.linspace(-np.pi / 2, np.pi / 2, n)
    ring = np.column_stack([0.5 * np.sin(phi), 0.5 * np.cos(phi)])
    v = np.vstack([np.column_stack([np.full(n, x), ring]) for x in (-0.2, 0.2)])
    f = np.array([t for i in range(n - 1) for t in ((i, i + 1, n + i + 1), (i, n + i + 1, n + i))])
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2], frame[:3, 3] = [0, 1, 0], [-1, 0, 0], [0, 0, 1], [0, 0, 0.5]
    assert plies.pad_curvature(500.0, frame, 0.6, TriSurface(v, f)) == pytest.approx(2.0)
    assert plies.pad_curvature(None, frame, 0.6, TriSurface(v, f)) == 0.0


def test_a_flat_pad_pressed_into_a_female_mould_is_held_on_it_not_in_it(tmp_path):
    """The pads' footprints are pinned, so no collision moves them: a flat 600 x 150 mm pad at the
    trough's bottom has its ends sqrt(0.3² + R²) - R = 30.0 mm behind it (by hand). Held by
    ``plies.keep_outside`` from frame 2 on, its pinned cloth lies on the mould's working side, and the
    middle (already on the side) stays where the pad holds it."""
    v, f = stl_tool(tmp_path, "mixed")
    flat, _frame = _pad_on_trough()
    pad_faces = np.array(
        [
            t
            for j in range(15)
            for i in range(60)
            for t in (
                (j * 61 + i, j * 61 + i + 1, (j + 1) * 61 + i + 1),
                (j * 61 + i, (j + 1) * 61 + i + 1, (j + 1) * 61 + i),
            )
        ]
    )
    before = behind_mm(flat)
    assert before.max() == pytest.approx(1000.0 * (np.hypot(0.3, R) - R), abs=0.05)
    scene, ob = _object(flat + [0, 0, 0.001], pad_faces, np.ones(len(flat), bool))
    tv, tf = outward_faces(v / 1000.0, f)
    mould = mesh_object("tool", tv, tf, scene.collection)
    contact.add_contact_surface(mould, contact.TOOL_OUTER_M, 0.0)
    plies.keep_outside(ob, mould.name, 0.125e-3, 2)
    frames = 4
    p = cloth.cloth_params(flat, pad_faces, 300.0, 55.0, 0.5, 0.2 / frames, step_s=cloth.STEP_S)
    mod = ob.modifiers.new("cloth", "CLOTH")
    cloth.apply(mod.settings, p)
    mod.settings.vertex_group_mass, mod.settings.pin_stiffness = "pin", 1.0
    mod.collision_settings.use_collision = False
    co = _step(scene, ob, mod, frames)
    assert behind_mm(co).max() <= 1.0
    middle = np.abs(flat[:, 1]) < 0.05  # 0.8 mm over the bottom at most: on the side already
    assert np.abs(co[middle] - flat[middle] - [0, 0, 0.001]).max() < 1e-4
