"""Blender cloth against mechanics: process time, cantilever and two-pad sag vs the heavy elastica.

Small strips meshed like plies at the simulation's resolution (20 mm), cloth set up by
``core.motion.cloth`` exactly as the lay-up is; references from ``core.drape.mechanics`` (scipy BVP).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import calibration  # noqa: E402
from plyteam.core.drape import mechanics  # noqa: E402
from plyteam.core.motion import cloth  # noqa: E402

pytestmark = pytest.mark.bpy


STEPS = [cloth.STEP_S, cloth.FIBRE_STEP_S]  # the default step, and the fibre-stiff tension's


@pytest.mark.parametrize("step_s", STEPS)
@pytest.mark.parametrize("c_mm", [30.0, 55.0, 90.0])  # dry NCF, woven prepreg, UD prepreg defaults
def test_cantilever_tip_drop_matches_the_heavy_elastica_within_10_percent(c_mm, step_s):
    length = 2 * c_mm / 1000  # ASTM D1388 / Peirce overhang: the sensitive range of the test
    want = mechanics.cantilever_tip_drop(length, c_mm / 1000)
    assert calibration.cantilever_drop(length, c_mm, step_s=step_s) == pytest.approx(want, rel=0.10)


@pytest.mark.parametrize("step_s", STEPS)
@pytest.mark.parametrize("chord", [0.25, 0.2, 0.15])
def test_two_pad_mid_span_sag_matches_the_clamped_heavy_elastica_within_10_percent(chord, step_s):
    want = mechanics.held_loop_sag(0.3, chord, 0.055)
    assert calibration.held_loop_sag(0.3, chord, 55.0, step_s=step_s) == pytest.approx(want, rel=0.10)


def test_pads_at_the_flat_distance_hold_the_strip_practically_flat():
    # carbon fibre does not stretch: held at its own length the span barely sags under its weight
    assert calibration.held_loop_sag(0.3, 0.3, 55.0) < 0.01


def test_a_metre_span_held_at_its_flat_distance_neither_stretches_nor_sags():
    # the inextensible elastica cannot sag between pads at the flat distance; the cloth may stretch
    # at most 0.05 % under its own weight and sag at most 1 % of the span (docs/simulation.md); with
    # tension as soft as compression (the default 20 ms step's calibration) it stretches 0.10 % and
    # sags 18 mm: fibre-stiff tension needs the 5 ms step
    held = calibration.held_span(1.0, 1.0, 55.0, settle_s=12.0, frames=48, step_s=cloth.FIBRE_STEP_S)
    assert held.max_strain < 0.0005
    assert held.sag_m < 0.01


def test_cloth_runs_in_process_time_whatever_the_frame_rate_free_fall_is_half_g_t_squared():
    # one frame = time_scale/fps process seconds: the same 1.5 s of fall in 12 or 36 frames; a slack
    # cloth (the stiff production ply lags in Blender's implicit solver, see docs/simulation.md)
    for frames in (12, 36):
        drop = calibration.free_fall(1.5, frames=frames, slack=True)
        assert drop == pytest.approx(0.5 * mechanics.G * 1.5**2, rel=0.05)


def test_a_stiff_ply_falls_half_g_t_squared_with_fine_solver_steps():
    # the production cloth (bending length 50 mm, stiff springs): at the calibrated 20 ms step Blender's
    # implicit solver lags far behind free fall (docs/simulation.md), at 0.8 ms steps it does not
    ref = 0.5 * mechanics.G * 1.5**2
    assert calibration.free_fall(1.5, frames=36, step_s=0.0008) == pytest.approx(ref, rel=0.05)


def test_mass_comes_from_areal_weight_and_area_and_bending_from_the_bending_length():
    v, f = calibration.strip(0.5, 0.2, 0.02)
    a = cloth.cloth_params(v, f, 300.0, 50.0, 0.1, 0.5)
    b = cloth.cloth_params(v, f, 600.0, 100.0, 0.1, 0.5)
    assert a.mass_per_vertex_kg * len(v) == pytest.approx(0.3 * 0.1, rel=1e-6)  # 300 g/m² × 0.1 m²
    assert b.mass_per_vertex_kg == pytest.approx(2 * a.mass_per_vertex_kg)
    assert b.bending == pytest.approx(16 * a.bending)  # B = W c³: twice the weight, twice the length
    assert replace(a, quality=1).quality == 1 and a.quality == int(np.ceil(0.5 / cloth.STEP_S))
