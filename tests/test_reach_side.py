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
from plyteam.core.cell import load_cell
from plyteam.core.grippers import FAR_SIDE_DEG, faces_away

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
