"""The plan check's reach bound for a pad (``core.checks.plan_poses``), worked out by hand for the KR 210
R2700-2 of tests/data/kr210_cell (a1 330, d1 645, a2 1150, a3 115, d4 1220, d6 215 mm; two 600 mm pads
on a bar at ±225 mm, the stack 450 mm). It must never refuse a pose the arm reaches: a pad on a bar's
slot lies the slot's offset and the stack beside the flange, which the arm-and-pad bound (reach 2700 +
600 = 3300 mm) left out (the 80-ply plate on the KR 210 cell: a drop the analysis placed was refused
by the simulation as 24 mm beyond it)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.checks.plan_poses import _pad_reach_mm, _reach_gap_mm
from plyteam.core.inputs.cell import load_cell

CELL = Path(__file__).resolve().parent / "data" / "kr210_cell" / "cell.json"

# base top to A2, the upper arm, A3 to the wrist centre, the flange, the stack, the slot, a pad
BOUND_MM = math.hypot(330.0, 645.0) + 1150.0 + math.hypot(1220.0, 115.0) + 215.0 + 450.0 + 225.0 + 600.0


def test_a_real_arms_pad_reach_is_the_chain_of_its_links_bar_and_pad():
    cell = load_cell(CELL)
    r1 = cell.robots[0]
    assert abs(BOUND_MM - 4589.925) < 0.001  # 724.517 + 1150 + 1225.408 + 215 + 450 + 225 + 600
    for g in r1.grippers:
        assert _pad_reach_mm(r1, g.id) == pytest.approx(BOUND_MM, abs=1e-9)


def test_a_point_straight_above_the_rails_end_is_refused_only_beyond_the_bound():
    cell = load_cell(CELL)
    r1 = cell.robots[0]
    top = r1.shoulder(r1.axis.min_mm)  # the base top at the carriage's first position: (-2000, -2200, 1000)
    assert top.tolist() == [-2000.0, -2200.0, 1000.0]
    # straight up from the base top, and 10 mm either side of the bound
    inside = top + np.array([0.0, 0.0, BOUND_MM - 10.0])
    outside = top + np.array([0.0, 0.0, BOUND_MM + 10.0])
    assert _reach_gap_mm(cell, "R1.G1", inside) == pytest.approx(-10.0, abs=1e-6)
    assert _reach_gap_mm(cell, "R1.G1", outside) == pytest.approx(10.0, abs=1e-6)
    # the old arm-and-pad bound (3300 mm) refused a pose 3324 mm out; this one does not
    assert _reach_gap_mm(cell, "R1.G1", top + np.array([0.0, 0.0, 3324.0])) < 0
