"""Dependency matrix on hand-made plybooks: overlaps, edge contact, stacking, cycles, derived relations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from analysis_helpers import rect_ply, write_book, write_woven
from plyteam.core.analysis.analyze import analyze
from plyteam.core.analysis.dependencies import Surface, candidate_pairs, dependencies
from plyteam.core.base.errors import InputError
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook

ROOT = Path(__file__).resolve().parents[1]


def _graph(path):
    book = load_plybook(path)
    return analyze(book, load_cell(book.default_cell)).graph


@pytest.fixture(scope="module")
def hand(tmp_path_factory):
    plies = [
        rect_ply("A", 1, 500, -200, 1000, 400),  # x 500..1500, s -200..200
        rect_ply("B", 2, 1300, -200, 400, 400, offset=0.25),  # x 1300..1700: overlaps A on 200 x 400
        rect_ply("C", 3, 500, 200, 400, 400),  # s 200..600: touches A along s = 200 only
        rect_ply("D", 4, 1350, -100, 300, 200, offset=0.5),  # on B, and on A over x 1350..1500
        rect_ply("E", 5, 3000, -200, 400, 400),  # far away
    ]
    return _graph(write_book(tmp_path_factory.mktemp("deps"), plies))


def test_overlaps_found_by_hand(hand):
    assert set(hand.pairs) == {("A", "B"), ("A", "D"), ("B", "D")}
    area = {(o.lower, o.upper): o.area_mm2 for o in hand.overlaps}
    # A ∩ B is 200 x 400 on the surface; the 3 mm edge tolerance trims a rim of A's outline
    assert area[("A", "B")] == pytest.approx(197 * 394, rel=0.01)
    assert area[("A", "D")] == pytest.approx(147 * 200, rel=0.01)


def test_edge_contact_and_distant_plies_do_not_depend(hand):
    assert not any("C" in p or "E" in p for p in hand.pairs)


def test_hull_reduction_and_immediate(hand):
    assert set(hand.hull) == {("A", "B"), ("A", "D"), ("B", "D")}
    assert set(hand.reduction) == {("A", "B"), ("B", "D")}  # A -> D is implied by A -> B -> D
    imm = set(hand.immediate)
    assert ("A", "B") in imm and ("B", "D") in imm
    assert ("A", "D") not in imm  # B must come between
    assert ("B", "A") not in imm and ("D", "A") not in imm  # never against the order
    assert ("C", "E") in imm and ("E", "C") in imm and ("A", "C") in imm and ("C", "A") in imm
    assert ("C", "D") in imm and ("D", "C") in imm  # C depends on nothing
    assert hand.levels() == {"A": 0, "B": 1, "C": 0, "D": 2, "E": 0}


def test_dependency_matrix_agrees_with_its_pairs(hand):
    m = hand.matrix()
    ids = hand.plies
    assert {(ids[i], ids[j]) for i, j in zip(*np.nonzero(m), strict=True)} == set(hand.pairs)


@pytest.mark.slow
def test_cyclic_stacking_is_an_error_listing_the_cycle(tmp_path):
    """X over Y, Y over Z, Z over X, measured from their surface offsets (see write_woven)."""
    path = write_woven(tmp_path / "woven")
    with pytest.raises(
        InputError, match=r"cyclic stacking: (X -> Z -> Y -> X|Y -> X -> Z -> Y|Z -> Y -> X -> Z)"
    ):
        _graph(path)
    # by plybook sequence the same plies stack fine
    doc = path.read_text().replace('"stacking": "offset"', '"stacking": "sequence"')
    path.write_text(doc)
    assert set(_graph(path).pairs) == {("X", "Y"), ("X", "Z"), ("Y", "Z")}


def test_offset_stacking_overrides_the_sequence(tmp_path):
    plies = [
        rect_ply("TOP", 1, 500, -200, 600, 400, offset=1.0),
        rect_ply("LOW", 2, 800, -200, 600, 400, offset=0.0),
    ]
    g = _graph(write_book(tmp_path / "b", plies, stacking="offset"))
    assert g.pairs == (("LOW", "TOP"),)
    assert g.overlaps[0].offset_mm == pytest.approx(1.0, abs=0.3)
    g = _graph(write_book(tmp_path / "c", plies))
    assert g.pairs == (("TOP", "LOW"),)


def test_pair_search_uses_boxes_not_all_pairs():
    """A row of plies along the mould: each box meets only its neighbours'."""
    rng = np.random.default_rng(1)
    surfaces = []
    for k in range(60):
        x0 = 300.0 * k
        v = np.column_stack([rng.uniform(x0, x0 + 350, 20), rng.uniform(-100, 100, 20), np.full(20, 1800.0)])
        surfaces.append(Surface(f"S{k}", k, 0.25, v, np.zeros((0, 3), int), v[:, :2], None, np.zeros(0, int)))
    pairs = candidate_pairs(surfaces)
    assert all(j - i == 1 for i, j in pairs)
    assert len(pairs) <= 59


@pytest.mark.slow
def test_sample_dependencies_are_a_deep_dag_with_parallelism():
    book = load_plybook(ROOT / "samples" / "semicylinder" / "plybook.json")
    g = analyze(book, load_cell(book.default_cell)).graph
    levels = g.levels()
    assert max(levels.values()) >= 3  # several levels deep
    assert sum(v == 0 for v in levels.values()) >= 5  # much parallelism at the bottom
    assert ("P01", "P18") in g.pairs and ("P18", "P21") in g.pairs
    # mirrored pairs about the crown never depend on each other
    for a, b in (
        ("P02", "P03"),
        ("P04", "P05"),
        ("P08", "P09"),
        ("P15", "P16"),
        ("P19", "P20"),
        ("P22", "P23"),
    ):
        assert (a, b) not in g.hull and (b, a) not in g.hull
    # a real overlap both ways round the stack order is impossible
    assert not set(g.pairs) & {(b, a) for a, b in g.pairs}
    assert set(g.reduction) <= set(g.pairs) <= set(g.hull)


def test_dome_flange_segments_only_touch_and_the_gores_end_on_their_rim_strips():
    """The flange segments (60° each) only touch; their inner strips turn up the cap's rim, where the
    gores (100° each, centred on 45° + k·90°) end on top of them: each gore on the segments it spans."""
    book = load_plybook(ROOT / "samples" / "dome" / "plybook.json")
    g = analyze(book, load_cell(book.default_cell)).graph
    assert not any(a.startswith("F") and b.startswith("F") for a, b in g.pairs)
    spans = {f"G{k + 1}": (45 + 90 * k - 50, 45 + 90 * k + 50) for k in range(4)}

    def inside(edge: float, a0: float, a1: float) -> bool:  # a segment edge strictly inside a gore's span
        return any(a0 < edge + turn < a1 for turn in (-360, 0, 360))

    # a 60° segment overlaps a 100° gore exactly when one of its edges lies inside the gore's span
    under = {
        (f"F{j + 1}", gore)
        for gore, (a0, a1) in spans.items()
        for j in range(6)
        if inside(60 * j, a0, a1) or inside(60 * j + 60, a0, a1)
    }
    assert {(a, b) for a, b in g.pairs if a.startswith("F")} == under
    assert {("G1", "C1"), ("G2", "C1"), ("G3", "C1"), ("G4", "C1")} <= set(g.pairs)


def test_unknown_stacking_rule():
    with pytest.raises(InputError, match="unknown stacking rule"):
        dependencies([], stacking="gravity")


def test_ply_inside_a_cut_out_does_not_depend_on_the_frame_around_it(tmp_path):
    """A window doubler (800 x 800 with a 400 x 400 cut-out) and a 400 x 400 patch exactly in the hole."""
    frame = rect_ply("W", 1, 1000, -400, 800, 800)
    frame["holes"] = [[[200, 200], [600, 200], [600, 600], [200, 600]]]
    patch = rect_ply("H", 2, 1200, -200, 400, 400)
    cover = rect_ply("C", 3, 900, -500, 1000, 1000)
    book = load_plybook(write_book(tmp_path / "b", [frame, patch, cover]))
    w = book.ply("W")
    assert w.outline.area == pytest.approx(800 * 800 - 400 * 400)
    assert len(w.outline.interiors) == 1
    g = analyze(book, load_cell(book.default_cell)).graph
    assert set(g.pairs) == {("W", "C"), ("H", "C")}
    area = {(o.lower, o.upper): o.area_mm2 for o in g.overlaps}
    assert area[("W", "C")] == pytest.approx(480_000, rel=0.02)  # the frame's own area, under the cover


def test_offset_stacking_falls_back_to_the_sequence_when_plies_are_not_lifted(tmp_path):
    # both on the bare surface: the measured lift is noise around 0 and must not decide; the plybook
    # sequence says LATE is on top (a one-way measurement would see the faces' chord sag, +0.07 mm);
    # "lift": "none" keeps them on the bare surface (by default the loader would lift LATE onto EARLY)
    plies = [rect_ply("LATE", 2, 500, -200, 900, 400), rect_ply("EARLY", 1, 800, -200, 600, 400)]
    g = _graph(write_book(tmp_path / "b", plies, stacking="offset", lift="none"))
    assert g.pairs == (("EARLY", "LATE"),)
    assert abs(g.overlaps[0].offset_mm) < 0.05
    lifted = [
        rect_ply("LATE", 2, 500, -200, 900, 400),
        rect_ply("EARLY", 1, 800, -200, 600, 400, offset=0.13),
    ]
    g = _graph(write_book(tmp_path / "c", lifted, stacking="offset"))
    assert g.pairs == (("LATE", "EARLY"),)  # half a ply thickness is measurable
    assert g.overlaps[0].offset_mm == pytest.approx(0.13, abs=0.03)


@pytest.mark.slow
def test_sample_stacking_by_measured_offset_agrees_with_the_sequence(tmp_path):
    """The sample's meshes are lifted by the plies below them: geometry and plybook order must agree."""
    import json
    import shutil

    shutil.copytree(ROOT / "samples" / "semicylinder", tmp_path / "semi")
    path = tmp_path / "semi" / "plybook.json"
    doc = json.loads(path.read_text())
    doc["stacking"] = "offset"
    path.write_text(json.dumps(doc))
    by_offset = _graph(path)
    by_sequence = _graph(ROOT / "samples" / "semicylinder" / "plybook.json")
    assert set(by_offset.pairs) == set(by_sequence.pairs)
    lifts = [o.offset_mm for o in by_offset.overlaps]
    assert min(lifts) > 0.2 and max(lifts) < 2.0  # one to a few ply thicknesses (0.26..0.45 mm)
