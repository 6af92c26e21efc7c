"""Which side of a ply the gripper touches: its flat pattern must be seen from outside the mould.

The loader orients each ply by its UV winding (counter-clockwise UV <=> outward normal); a flat pattern
exported as seen from the mould side therefore yields normals pointing into the tool, and the gripper
would pick the piece upside down. Caught here, with the fix named; ``"flip_uv": true`` mirrors it.
A ply far off the tool surface is in another frame or unit than the tool (see ``transform``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from ..base.errors import InputError
from .measures import face_normals
from .surface import TriSurface

#: plies may lie this far off the tool (besides the whole stack's thickness) before they count as misplaced
OFF_TOOL_MM = 25.0
#: faces per ply tested (spread over the mesh): a majority vote and a median need no more
SAMPLES = 300


class _PlyLike(Protocol):
    id: str
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    thickness_mm: float


def check_sides(surface: TriSurface, plies: Sequence[_PlyLike], where: str) -> None:
    """One InputError for the first ply seen from the mould side or lying off the tool."""
    stack = sum(p.thickness_mm for p in plies)
    for p in plies:
        pick = np.unique(np.linspace(0, len(p.faces) - 1, min(len(p.faces), SAMPLES)).astype(int))
        n, area = face_normals(p.vertices, p.faces[pick], p.uv)
        cen = p.vertices[p.faces[pick]].mean(axis=1)
        _q, face, height = surface.project(cen)
        off = float(np.median(np.abs(height)))
        if off > OFF_TOOL_MM + stack:
            raise InputError(
                f"{where}: ply {p.id} lies {off:.0f} mm off the tool surface (median): is it in "
                "another frame or unit than the tool? (see the plybook's 'transform' and 'units')"
            )
        facing = float(np.sum(area * np.sign(np.einsum("ij,ij->i", n, surface.normals[face]))) / area.sum())
        if facing < 0:
            raise InputError(
                f"{where}: ply {p.id}: flat pattern is seen from the mould side (its normals point "
                "into the tool on {:.0%} of its area); export it seen from the gripper side, or set "
                '"flip_uv": true on the ply to mirror it'.format((1 - facing) / 2)
            )
