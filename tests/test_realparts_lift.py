"""Plies draped on the bare mould are lifted by the stack below, per vertex (worked out by hand).

On the R 1000 crown, all at offset 0 (as a draping tool exports them), thickness 0.25 mm:
A x 500..1500; B x 1000..2000 (half on A); C x 1100..1400 (on A and B). Mid-planes after lifting:
A 0.125 everywhere; B 0.375 over A (x < 1500) and 0.125 beyond; C 0.625.
"""

from __future__ import annotations

import numpy as np
import pytest
from analysis_helpers import Z_AXIS, R, rect_ply, write_book
from plyteam.core.analysis.analyze import analyze
from plyteam.core.base.errors import InputError
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook


def _plies(offsets=(0.0, 0.0, 0.0)):
    return [
        rect_ply("A", 1, 500, -200, 1000, 400, offset=offsets[0]),
        rect_ply("B", 2, 1000, -200, 1000, 400, offset=offsets[1]),
        rect_ply("C", 3, 1100, -150, 300, 300, offset=offsets[2]),
    ]


def _lift(p):
    return np.hypot(p.vertices[:, 1], p.vertices[:, 2] - Z_AXIS) - R


def test_bare_mould_plies_lifted_by_the_stack(tmp_path):
    book = load_plybook(write_book(tmp_path / "b", _plies()))
    a, b, c = book.plies
    assert _lift(a) == pytest.approx(np.full(len(a.vertices), 0.125), abs=2e-3)
    x = b.vertices[:, 0]
    assert _lift(b)[x < 1480] == pytest.approx(np.full((x < 1480).sum(), 0.375), abs=2e-3)
    assert _lift(b)[x > 1520] == pytest.approx(np.full((x > 1520).sum(), 0.125), abs=2e-3)
    assert _lift(c) == pytest.approx(np.full(len(c.vertices), 0.625), abs=2e-3)
    g = analyze(book, load_cell(book.default_cell)).graph
    assert set(g.pairs) == {("A", "B"), ("A", "C"), ("B", "C")}


def test_offset_stacking_agrees_after_lifting(tmp_path):
    book = load_plybook(write_book(tmp_path / "b", _plies(), stacking="offset"))
    g = analyze(book, load_cell(book.default_cell)).graph
    assert set(g.pairs) == {("A", "B"), ("A", "C"), ("B", "C")}
    measured = {(o.lower, o.upper): o.offset_mm for o in g.overlaps}
    assert measured == pytest.approx(
        {("A", "B"): 0.25, ("B", "C"): 0.25, ("A", "C"): 0.5}, abs=0.05
    )  # its own accuracy


@pytest.mark.slow
def test_already_stacked_or_lift_none_is_kept(tmp_path):
    stacked = load_plybook(write_book(tmp_path / "s", _plies((0.125, 0.375, 0.625))))
    assert _lift(stacked.plies[1]) == pytest.approx(np.full(len(stacked.plies[1].vertices), 0.375), abs=1e-6)
    bare = load_plybook(write_book(tmp_path / "n", _plies(), lift="none"))
    assert np.abs(_lift(bare.plies[2])).max() < 1e-6


def test_lift_value_checked(tmp_path):
    with pytest.raises(InputError, match="'lift' must be one of auto, none"):
        load_plybook(write_book(tmp_path / "b", _plies(), lift="yes"))
