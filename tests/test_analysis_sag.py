"""Predicted carried sag (core.drape.sag) against an independently solved strip, and the analysis' screen.

The reference here is not core.drape.mechanics: a discrete elastica (N rigid links, bending energy at the
joints, weight at the link centres) whose equilibrium is found by minimising its potential energy.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from analysis_helpers import rect_ply, write_book
from plyteam.core.analysis.analyze import analyze
from plyteam.core.analysis.durations import build_instance
from plyteam.core.cli.commands.analyze import sag_notes
from plyteam.core.drape.mechanics import cantilever_tip_drop
from plyteam.core.drape.sag import Pad, carried_chords, predict_carried_sag, sustained_sag
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook
from plyteam.core.synthetic.books import cell_document
from scipy.optimize import minimize
from shapely.geometry import Polygon, box

N = 80


def _shape(theta: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions of links of length h at angles theta (radians below the horizontal)."""
    x = np.concatenate([[0.0], np.cumsum(h * np.cos(theta))])
    y = np.concatenate([[0.0], -np.cumsum(h * np.sin(theta))])
    return x, y


def _energy(theta: np.ndarray, h: float, c: float, clamped_end: bool) -> tuple[float, np.ndarray]:
    """Potential energy per unit weight and its gradient: c³/2 ∫κ² ds + ∫ y ds over the links (joint
    k bends by the angle between links k−1 and k; a clamp is a level link before the first / after
    the last; each link's weight acts at its centre)."""
    n = len(theta)
    ends = np.concatenate([[0.0], theta, [0.0]]) if clamped_end else np.concatenate([[0.0], theta])
    d = np.diff(ends)
    bend = 0.5 * c**3 * np.sum(d**2) / h
    g_bend = c**3 / h * (d[:n] - (d[1:] if clamped_end else np.append(d[1:], 0.0)))
    lever = n - np.arange(n) - 0.5  # links below a link's centre, counting it half
    weight = -(h**2) * np.sum(np.sin(theta) * lever)
    return float(bend + weight), g_bend - h**2 * np.cos(theta) * lever


def discrete_cantilever_drop(length: float, c: float) -> float:
    h = length / N
    res = minimize(
        _energy, np.full(N, 0.1), args=(h, c, False), jac=True, method="BFGS", options={"gtol": 1e-10}
    )
    return float(-_shape(res.x, h)[1][-1])


def discrete_loop_sag(length: float, chord: float, c: float) -> float:
    h = length / N
    s = (np.arange(N) + 0.5) / N
    guess = 0.5 * np.sin(2 * np.pi * s)
    cons = [
        {"type": "eq", "fun": lambda t: np.sum(h * np.cos(t)) - chord, "jac": lambda t: -h * np.sin(t)},
        {"type": "eq", "fun": lambda t: np.sum(h * np.sin(t)), "jac": lambda t: h * np.cos(t)},
    ]
    res = minimize(
        _energy,
        guess,
        args=(h, c, True),
        jac=True,
        method="SLSQP",
        constraints=cons,
        options={"ftol": 1e-14, "maxiter": 500},
    )
    assert res.success, res.message
    return float(-_shape(res.x, h)[1].min())


def _pad(u0: float, u1: float, width: float, drop_x: float, normal=(0.0, 0.0, 1.0)) -> Pad:
    fp = box(u0, 0.0, u1, width)
    c = np.array([(u0 + u1) / 2, width / 2])
    return Pad(fp, c, np.array([drop_x, 0.0, 0.0]), np.array(normal))


def test_one_pad_at_the_end_of_a_strip_drops_as_the_heavy_cantilever_of_its_overhang():
    # a 500 x 150 mm strip, the pad over its first 100 mm: 400 mm hang free (c = 90 mm: large deflection)
    strip = box(0, 0, 500, 150)
    got = predict_carried_sag(strip, [_pad(0, 100, 150, 0.0)], 90.0)
    assert got.overhang_mm == pytest.approx(400.0, abs=0.5)
    ref = 1e3 * discrete_cantilever_drop(0.4, 0.09)
    assert ref > 200  # well beyond small deflection: the test checks the large-deflection elastica
    assert got.sag_mm == pytest.approx(ref, rel=0.03)


def test_a_pad_reaching_past_a_tapering_ply_holds_only_the_cloth_under_it():
    # a triangle 500 mm deep, 600 mm at its base; one 600 x 150 mm pad across its middle (x 175..325)
    # reaches past both slanted edges: the base corners cantilever from where the pad meets those
    # edges (175, 105) and (175, 495), 204 mm away, not from the pad's own ends 175 mm away
    tri = Polygon([(0, 0), (500, 300), (0, 600)])
    pad = Pad(box(175, 0, 325, 600), np.array([250.0, 300.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]))
    got = predict_carried_sag(tri, [pad], 90.0)
    assert got.overhang_mm == pytest.approx(np.hypot(175.0, 105.0), abs=1.0)
    assert got.sag_mm == pytest.approx(1e3 * discrete_cantilever_drop(np.hypot(0.175, 0.105), 0.09), rel=0.03)


def test_the_sustained_sag_is_the_static_drop_under_a_swing_and_keeps_a_drop_that_lasts():
    # the simulation's sag_mm: a 150 mm static drop with a 3-frame swing of +-80 mm around it reads
    # 150 (the single-frame peak is 219); a drop of 300 mm lasting 2 of a 3-frame window counts in full
    swing = [150.0 + 80.0 * np.sin(2 * np.pi * k / 3) for k in range(12)]
    assert max(swing) > 215
    assert sustained_sag(swing, 3) == pytest.approx(150.0, abs=1e-9)
    assert sustained_sag([20, 30, 25, 800, 30, 20], 3) == 30  # one frame of swing
    assert sustained_sag([20, 30, 300, 300, 30, 20], 3) == 300  # two frames: it lasts
    assert sustained_sag([40, 90], 3) == 65 and sustained_sag([], 3) == 0.0


@pytest.mark.parametrize("ratio", [1.5, 10.0, 20.0])
def test_the_shot_cantilever_agrees_with_the_collocation_elastica(ratio):
    # two numerical methods on one equation: RK4 shot from the free end (core.drape.sag, up to ~14 c; beyond
    # it core.drape.sag falls back) against scipy's collocation (core.drape.mechanics, validated in
    # test_mechanics)
    c = 50.0
    got = predict_carried_sag(box(0, 0, 100 + ratio * c, 150), [_pad(0, 100, 150, 0.0)], c).sag_mm
    assert got == pytest.approx(1e3 * cantilever_tip_drop(ratio * c * 1e-3, c * 1e-3), rel=0.005)


def test_short_stiff_overhang_matches_the_euler_bernoulli_beam():
    # 40 mm overhang, c = 90 mm: tip drop = w L⁴ / (8 B) = L⁴ / (8 c³)
    got = predict_carried_sag(box(0, 0, 140, 150), [_pad(0, 100, 150, 0.0)], 90.0)
    assert got.sag_mm == pytest.approx(40.0**4 / (8 * 90.0**3), rel=0.03)


def test_two_pads_carried_closer_than_their_flat_distance_sag_as_the_clamped_loop():
    # 1000 x 150 mm strip, pads over both 100 mm ends, carried 5 % closer: 800 mm of cloth on a 755 mm chord
    strip = box(0, 0, 1000, 150)
    pads = [_pad(0, 100, 150, 0.0), _pad(900, 1000, 150, 855.0)]
    got = predict_carried_sag(strip, pads, 55.0)
    ref = 1e3 * discrete_loop_sag(0.8, 0.755, 0.055)
    assert ref > 100
    assert got.span_sag_mm == pytest.approx(ref, rel=0.03)
    assert got.sag_mm == pytest.approx(ref, rel=0.03)
    assert got.chord_ratio == pytest.approx(0.95, abs=1e-6)


def test_a_nearly_taut_span_sags_by_its_slack_a_little_above_the_elastica():
    # 2 % slack: the clamped Euler mode (2/π)√(ℓδ) stands in for the solve, conservative by under 5 %
    strip = box(0, 0, 1000, 150)
    pads = [_pad(0, 100, 150, 0.0), _pad(900, 1000, 150, 884.0)]
    got = predict_carried_sag(strip, pads, 55.0).sag_mm
    ref = 1e3 * discrete_loop_sag(0.8, 0.784, 0.055)
    assert ref <= got <= 1.05 * ref


def test_two_pads_at_their_flat_distance_hold_an_inextensible_strip_without_sag():
    strip = box(0, 0, 1000, 150)
    got = predict_carried_sag(strip, [_pad(0, 100, 150, 0.0), _pad(900, 1000, 150, 900.0)], 55.0)
    assert got.sag_mm == pytest.approx(0.0, abs=0.5)


def test_cloth_beside_a_sagging_span_hangs_from_it():
    # the pads cover 100 of 300 mm across: the 200 mm beside the span cantilevers from the sagging loop
    strip = box(0, -100, 1000, 200)
    pads = [_pad(0, 100, 100, 0.0), _pad(900, 1000, 100, 855.0)]
    got = predict_carried_sag(strip, pads, 55.0)
    loop = 1e3 * discrete_loop_sag(0.8, 0.755, 0.055)
    side = 1e3 * discrete_cantilever_drop(0.1, 0.055)
    assert got.sag_mm == pytest.approx(loop + side, rel=0.04)


def test_a_wrap_is_carried_flat_with_the_documented_slack():
    # drops 120° apart round a mould: carried flat, 3 % closer than the flat distance (not the drop chord)
    pads = [
        _pad(0, 100, 150, 0.0, (0.0, -np.sin(np.radians(60)), np.cos(np.radians(60)))),
        _pad(1900, 2000, 150, 300.0, (0.0, np.sin(np.radians(60)), np.cos(np.radians(60)))),
    ]
    assert carried_chords(pads) == pytest.approx([0.97 * 1900.0])


@pytest.fixture(scope="module")
def square_book(tmp_path_factory):
    # a 600 x 500 mm UD ply on the crown: one snake along its long side or R2's smaller needle gripper
    return write_book(tmp_path_factory.mktemp("sag"), [rect_ply("S1", 1, 200.0, -250.0, 600.0, 500.0)])


def test_options_past_the_sag_limit_are_dropped_when_the_ply_has_one_within_it(square_book):
    book = load_plybook(square_book)
    cell = load_cell(book.default_cell)
    base = analyze(book, cell).ply("S1")
    sags = sorted({round(o.predicted_sag_mm, 1) for o in base.gripper_options})
    assert len(sags) == 2, sags  # snake and needle footprints leave different overhangs
    limit = 0.5 * (sags[0] + sags[1])
    strict = replace(cell, acceptance=replace(cell.acceptance, max_sag_mm=limit))
    an = analyze(book, strict)
    ply = an.ply("S1")
    assert ply.gripper_options and all(o.predicted_sag_mm <= limit for o in ply.gripper_options)
    assert ply.sag_dropped and all(o.predicted_sag_mm > limit for o in ply.sag_dropped)
    assert len(ply.gripper_options) + len(ply.sag_dropped) == len(base.gripper_options)
    assert [o.index for o in ply.gripper_options] == list(range(len(ply.gripper_options)))
    assert not ply.every_option_sags
    planned = build_instance(an).options_of("S1")  # what every planner chooses from
    assert {o.gripper_type for o in planned} == {o.gripper_type for o in ply.gripper_options}
    assert any(f"ply S1: dropped {len(ply.sag_dropped)} option" in line for line in sag_notes(an))


def test_a_ply_whose_every_option_sags_keeps_them_all_and_is_flagged(square_book):
    book = load_plybook(square_book)
    cell = load_cell(book.default_cell)
    tight = replace(cell, acceptance=replace(cell.acceptance, max_sag_mm=1.0))
    an = analyze(book, tight)
    ply = an.ply("S1")
    assert ply.every_option_sags and not ply.sag_dropped and len(ply.gripper_options) >= 2
    doc = an.to_json()["plies"][0]
    assert doc["sag"]["every_option_sags"] is True
    assert all(o["predicted_sag_mm"] > 1.0 for o in doc["gripper_options"])
    assert any("every option sags past the limit" in line for line in sag_notes(an))


def test_a_long_wrap_keeps_its_four_pad_option_when_the_two_pad_team_would_sag(tmp_path):
    # 300 mm along the axis, 2000 mm round the arc: a wrap; one span of ~1.7 m sags, three of ~0.55 m not
    cell = cell_document(4000.0) | {"max_grippers_per_ply": 4}
    book = write_book(tmp_path / "wrap", [rect_ply("W1", 1, 1500.0, -1000.0, 300.0, 2000.0)], cell)
    b = load_plybook(book)
    ply = analyze(b, load_cell(b.default_cell)).ply("W1")
    limit = load_cell(b.default_cell).acceptance.max_sag_mm
    assert {o.kind for o in ply.sag_dropped} == {"team"}
    assert all(o.predicted_sag_mm > limit for o in ply.sag_dropped)
    assert {o.kind for o in ply.gripper_options} == {"team_pairs"}
    assert all(o.predicted_sag_mm <= limit for o in ply.gripper_options)
