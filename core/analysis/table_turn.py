"""How a ply lies on the pick table: as the table layout says, or turned end for end to match its drop.

The table layout lays every flat pattern with its long side along the table's x (``table.angle_deg``),
its +u end one way. Whether that end goes to the +X or the -X end of the tool depends on the drape's
UV: a course whose UVs were mirrored (``flip_uv``, an export seen from the mould side) or mapped with
``angle_deg: 180`` runs the other way. Laid as the layout says, each robot then picks the end of the
ply that it must put down at the other end of the course: the carriages pass each other and the ply
turns end for end while carried (the two robots meet carrying it). Turned 180° on the table, every
grip lies on the table in the same order along the rails as at the drop.

The analysis turns the ply when the long side runs clearly against the table's along the rails (both
within :data:`ALONG_COS` of the rail direction); a ply can also say ``table_turn_deg`` itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from ..geometry.measures import Rect
from ..inputs.cell import Cell

#: the long side counts as running along the rails when its direction's share along them is at least
#: this (cos 60°): a ply laid round the arc of the tool, or a table turned across the rails, keeps the
#: layout as it is
ALONG_COS = 0.5


class TurnSource(Enum):
    LAYOUT = "layout"  # as the table layout lays it
    DROP = "drop"  # turned by the analysis to match the drop
    PLYBOOK = "plybook"  # the ply's own table_turn_deg


@dataclass(frozen=True)
class TableTurn:
    """The flat pattern turned ``deg`` (0 or 180) from the table layout, and who chose it; ``along``:
    the share of the long side along the rails at the drop (+: the layout's way, -: against it)."""

    deg: float
    source: TurnSource
    along: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "deg": self.deg,
            "source": self.source.value,
            "along_rails_at_drop": None if self.along is None else round(self.along, 3),
        }


def drop_along(rect: Rect, uv: np.ndarray, vertices: np.ndarray, rail: np.ndarray) -> float:
    """How the long side (+``rect.axis``) runs along ``rail`` at the drop, -1..1: the least-squares
    slope of the vertices' world position along the rail on their uv position along the long side,
    a developable drape's cosine of the angle between the two."""
    t = (np.asarray(uv, float) - np.asarray(rect.center_uv)) @ rect.axis
    w = np.asarray(vertices, float) @ rail
    var = float(np.dot(t - t.mean(), t - t.mean()))
    if var < 1e-9:
        return 0.0
    return float(np.clip(np.dot(t - t.mean(), w - w.mean()) / var, -1.0, 1.0))


def choose_turn(
    rect: Rect, uv: np.ndarray, vertices: np.ndarray, cell: Cell, given_deg: float | None
) -> TableTurn:
    """The ply's turn on the table: the plybook's, else 180° when the long side runs against the
    table's along the rails at the drop (:data:`ALONG_COS`), else the layout's."""
    if given_deg is not None:
        return TableTurn(float(given_deg), TurnSource.PLYBOOK)
    rail = np.asarray(cell.robots[0].axis.direction, float)
    along = drop_along(rect, uv, vertices, rail)
    a = np.radians(cell.table.angle_deg)
    table_along = float(np.array([np.cos(a), np.sin(a), 0.0]) @ rail)  # the table's long side on the rails
    if along * table_along <= -ALONG_COS * ALONG_COS and min(abs(along), abs(table_along)) >= ALONG_COS:
        return TableTurn(180.0, TurnSource.DROP, along)
    return TableTurn(0.0, TurnSource.LAYOUT, along)
