"""The heavy-elastica reference against independent closed forms (no Blender)."""

from __future__ import annotations

import numpy as np
import pytest
from plyteam.core.drape import mechanics as m


def test_stiff_cantilever_matches_the_small_deflection_beam():
    # c ≫ L: Euler–Bernoulli, tip drop = w L⁴ / (8 B) = L⁴ / (8 c³)
    assert m.cantilever_tip_drop(0.3, 1.0) == pytest.approx(0.3**4 / 8, rel=1e-3)


def test_peirce_cantilever_overhang_of_twice_the_bending_length_bends_to_41_5_degrees():
    # ASTM D1388 / Peirce: the line from clamp edge to tip is at 41.5° when the overhang is 2c
    sh = m.cantilever(0.2, 0.1)
    assert np.degrees(np.arctan2(-sh.y[-1], sh.x[-1])) == pytest.approx(41.5, abs=0.3)


def test_floppy_cantilever_hangs_nearly_straight_down_and_never_longer_than_itself():
    drop = m.cantilever_tip_drop(0.3, 0.02)
    assert 0.28 < drop < 0.3


def test_held_loop_small_sag_matches_the_clamped_euler_mode():
    # stiff strip, chord slightly below its length: y = δ/2 (1 − cos 2πx/L), L − d = π² δ² / (4L)
    length, chord = 0.3, 0.295
    assert m.held_loop_sag(length, chord, 2.0) == pytest.approx(
        2 / np.pi * np.sqrt(length * (length - chord)), rel=0.02
    )


def test_held_loop_closes_in_on_its_chord_and_rigidity_from_bending_length_round_trips():
    sh = m.held_loop(0.4, 0.2, 0.05)
    assert sh.x[-1] == pytest.approx(0.1, abs=1e-6) and abs(sh.theta[-1]) < 1e-6
    assert m.bending_length_m(m.flexural_rigidity_nm(0.07, 300), 300) == pytest.approx(0.07)
