"""The forming press (bpy): a UD ply stands off a doubly curved mould by its weight, lies on it pressed.

Reference: the analytic sphere. A ply lying on a spherical mould of radius R has its mid-surface half
its thickness above it, ``|p| − R = t/2`` at every vertex; the stand-off is the distance from there.
A flat 0.5 m square of UD prepreg (bending length 90 mm) held at its centre on the crown of an R 1 m
sphere must shear to follow it (its corners are 61 mm above the sphere when flat): by its weight alone
it bridges (measured 6.7 mm RMS, 27 mm max), pressed by the conforming press it lies on the mould
within the press's gap (2.7 mm RMS, 7.3 mm max).
"""

from __future__ import annotations

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import calibration  # noqa: E402
from plyteam.plyteam_addon.sim import press  # noqa: E402

pytestmark = pytest.mark.bpy

R, T = 1.0, 0.26e-3


def _standoff(co: np.ndarray) -> np.ndarray:
    return np.linalg.norm(co, axis=1) - R - T / 2


def test_a_ud_ply_stands_off_a_sphere_by_its_weight_and_lies_on_it_pressed():
    _, loose = calibration.laid_on_sphere(radius=R, thickness=T, pressed=False)
    _, pressed = calibration.laid_on_sphere(radius=R, thickness=T, pressed=True)
    off_loose, off_pressed = _standoff(loose), _standoff(pressed)
    rms = lambda x: float(np.sqrt(np.mean(x**2)))  # noqa: E731
    # unpressed it bridges: its corners stay in the air (measured 6.7 mm RMS, 27 mm max)
    assert rms(off_loose) > 3e-3 and off_loose.max() > 15e-3
    # pressed it lies on the sphere within the press's gap (press.GAP_M, 5 mm; measured 2.7 mm RMS,
    # 7.3 mm max): less than half the unpressed stand-off, max within the gap + 3 mm, nowhere pushed
    # more than 3 mm into the mould
    assert rms(off_pressed) < 0.5 * rms(off_loose)
    assert off_pressed.max() < press.GAP_M + 3e-3 and off_pressed.min() > -3e-3


def test_only_a_doubly_curved_region_is_pressed():
    drop = np.eye(4)
    drop[2, 3] = R
    sv, sf = calibration.sphere_cap(R, 0.6, 24)
    sphere = press.region(sv, sf, [drop], [(0.1, 0.1)], 0.35)
    # the angle defect of a cap of radius ρ = 0.4 m on a sphere is its area / R² ≈ π ρ² (0.5 rad)
    assert sphere is not None and press.needs_press(sphere)
    assert sphere.defect_rad == pytest.approx(np.pi * 0.4**2, rel=0.1)
    phi, xs = np.linspace(-0.6, 0.6, 25), np.linspace(-0.5, 0.5, 11)
    px, pp = np.meshgrid(xs, phi, indexing="ij")
    grid = np.column_stack([px.ravel(), R * np.sin(pp.ravel()), R * np.cos(pp.ravel())])
    n = len(phi)
    gf = np.array(
        [
            f
            for i in range(len(xs) - 1)
            for j in range(n - 1)
            for f in (
                (i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1),
                (i * n + j, (i + 1) * n + j + 1, i * n + j + 1),
            )
        ]
    )
    gv, gf = calibration.outward_faces(grid, gf)
    cylinder = press.region(gv, gf, [drop], [(0.1, 0.1)], 0.35)
    assert cylinder is not None and not press.needs_press(cylinder)
    assert abs(cylinder.defect_rad) < 1e-6
    # the press's pressed profile lies the ply's contact distance above the tool, along its normals
    final = press.final_offset(np.zeros(len(sphere.vertices)), T)
    down = press.profile(sphere, final, 1.0)
    assert np.allclose(np.linalg.norm(down, axis=1) - R, final, atol=1e-9)
    start = press.profile(sphere, final, 0.0)
    assert np.min(np.linalg.norm(start, axis=1) - R) >= press.START_M - 1e-9


def test_a_conformal_pad_takes_the_sphere_both_ways():
    """A doubly curved pad's footprint bent to curvature 1/R lies on the sphere of radius R touching
    the pad's centre, each point at its flat distance from the centre along the sphere (a great-circle
    arc); a snake's bend (along its length only) leaves the pad's sides standing off by w²/8R."""
    from plyteam.plyteam_addon.sim import plies

    frame = np.eye(4)
    frame[2, 3] = R
    u, v = np.meshgrid(np.linspace(-0.15, 0.15, 13), np.linspace(-0.15, 0.15, 13))
    flat = np.column_stack([u.ravel(), v.ravel(), np.full(u.size, R)])
    bent = plies.dome_bend(flat, frame, 1.0 / R)
    assert np.allclose(np.linalg.norm(bent, axis=1), R, atol=1e-9)
    arc = R * np.arccos(np.clip(bent[:, 2] / R, -1.0, 1.0))
    assert np.allclose(arc, np.hypot(flat[:, 0], flat[:, 1]), atol=1e-9)
    snake = plies.snake_bend(flat, frame, 1.0 / R)
    off = np.linalg.norm(snake, axis=1) - R
    assert off.max() == pytest.approx(0.15**2 / (2 * R), rel=0.02)  # 7.5 mm at the sides, 300 mm pad
