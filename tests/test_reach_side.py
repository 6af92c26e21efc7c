"""A drop on the far side of the tool: no arm lays it from its own side (worked out by hand).

R1 runs on the sample's -Y rail (facing +Y). A pad pressed along its normal has its wrist above the pad
along that normal: with the normal leaning more than 60° away from R1 the wrist is beyond the tool and
the arm would have to reach around it (the quarter cylinder's R2-side flank, reached by R1, put its
links into the tool on every such drop).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from plyteam.core.analysis import arm
from plyteam.core.analysis.grippers import FAR_SIDE_DEG, faces_away
from plyteam.core.inputs.cell import load_cell

CELL = Path(__file__).resolve().parents[1] / "samples" / "semicylinder" / "cell.json"


@pytest.fixture(scope="module")
def r1():
    return next(r for r in load_cell(CELL).robots if r.id == "R1")


def _normal(lean_deg: float, towards_y: float) -> np.ndarray:
    a = np.radians(lean_deg)
    return np.array([0.0, towards_y * np.sin(a), np.cos(a)])


def test_a_flank_leaning_away_past_the_limit_is_refused(r1):
    a = r1.table_axis_mm
    x = r1.axis.point(a)[0]
    side = -np.sign(r1.axis.origin_mm[1])  # +1: R1 on -Y faces +Y, the far side
    drop = np.array([x, 600.0, 1100.0])
    assert faces_away(r1, a, drop, _normal(70.0, side)) == pytest.approx(70.0)
    # the same lean on R1's own side, a crown drop, and just under the limit: R1 lays them
    assert faces_away(r1, a, drop, _normal(70.0, -side)) is None
    assert faces_away(r1, a, drop, _normal(0.0, side)) is None
    assert faces_away(r1, a, drop, _normal(FAR_SIDE_DEG - 1.0, side)) is None


def test_a_drop_whose_wrist_sits_over_the_pedestal_is_reached_from_along_the_rail_or_refused(r1):
    """A pad on a steep flank facing R1, 0.6 m across from its rail and 0.45 m under its base top: the
    wrist, 0.665 m out along the normal, sits over R1's pedestal, under its shoulder (worked out below)."""
    from dataclasses import replace

    from plyteam.core.analysis.grippers import _beside_pedestal

    a = 4000.0
    base = r1.shoulder(a)  # the base top
    towards = np.array([0.0, -np.sign(r1.axis.origin_mm[1]), 0.0])  # across the rail, to the tool
    n = -np.sin(np.radians(75.0)) * towards + np.array([0.0, 0.0, np.cos(np.radians(75.0))])
    drop = base + 600.0 * towards + np.array([0.0, 0.0, -450.0])
    wrist = arm.wrist_centre(drop[None], n[None])
    # by hand: 600 - 665 sin 75° = -42 mm across (behind A1), -450 + 665 cos 75° = -278 mm high
    assert float((wrist - base) @ towards) == pytest.approx(600 - 665 * np.sin(np.radians(75)), abs=0.1)
    assert wrist[2] - base[2] == pytest.approx(-450 + 665 * np.cos(np.radians(75)), abs=0.1)
    assert arm.under_shoulder(r1, a, wrist)
    b, why = _beside_pedestal(r1, a, drop[None], [wrist])
    assert why is None and b is not None
    # short of the drop towards the table, far enough that the wrist is 45°+ off the shoulder's vertical:
    # run along the rail = sqrt(need² - across²), need = 350 + (675 + 278) + 250 mm
    need = 350 + (675 - (wrist[2] - base[2])) + arm.BESIDE_MARGIN_MM
    assert a - b == pytest.approx(np.sqrt(need**2 - 42.3**2), abs=1.0)
    assert not arm.under_shoulder(r1, b, wrist)
    # a carriage that cannot move along its rail cannot lay it: refused with a reason a user can read
    fixed = replace(r1, axis=replace(r1.axis, min_mm=a, max_mm=a))
    b, why = _beside_pedestal(fixed, a, drop[None], [wrist])
    assert b is None and "pedestal" in why and r1.id in why
    # a crown drop far out is left where it is
    crown = base + 1500.0 * towards + np.array([0.0, 0.0, 300.0])
    up = arm.wrist_centre(crown[None], np.array([[0.0, 0.0, 1.0]]))
    assert _beside_pedestal(r1, a, crown[None], [up]) == (a, None)
    # one wrist of two out from under the shoulder will do (the rig turns the bar to it)
    assert _beside_pedestal(r1, a, drop[None], [wrist, up]) == (a, None)


def test_one_gripper_hangs_a_slot_offset_beside_the_flange_either_way():
    """The rig's bar: slots 0.45 m apart, the flange at the bar's middle; a pad on slot 0 of 3 puts the
    flange 0.45 m along the bar (the pad's Y = normal x direction) from the stack above it, and the bar
    turned half a turn puts it 0.45 m the other way."""
    assert arm.slot_offset_mm(0, 3) == -450.0 and arm.slot_offset_mm(1, 3) == 0.0
    assert arm.slot_offset_mm(1, 2) == 225.0
    drop, n, d = np.array([1000.0, 0.0, 500.0]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    mounted, turned = arm.single_wrists(drop, n, d, arm.slot_offset_mm(0, 3))
    # by hand: Y = z x x = +y; mounted: centre - (-450) y; turned: centre + (-450) y; 665 mm up
    assert np.allclose(mounted, [1000.0, 450.0, 1165.0]) and np.allclose(turned, [1000.0, -450.0, 1165.0])
