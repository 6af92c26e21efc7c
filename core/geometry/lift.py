"""Plies draped on the bare mould are lifted by the stack below them.

Draping tools export every ply on the mould surface itself; laid up, a ply rests on the plies below.
The analysis (stacking by offset, dependencies) and the simulation need the stacked shape, so a
plybook whose overlapping plies all coincide with each other is lifted here (``"lift": "auto"``,
the default; ``"none"`` keeps the meshes as given). A plybook whose plies already stand off each
other (by at least a quarter ply thickness where they overlap) is left as it is.

Rule, per vertex, in plybook sequence: the ply's underside is the highest top of the plies below that
cover the vertex (0 on the bare mould), and its mid-plane is lifted by underside + half its
thickness along the tool normal. A ply running off the edge of a ply below therefore steps down
over one edge of its mesh (a ramp as long as its mesh spacing), and where plies below overlap each
other the thickest stack counts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from .surface import TriSurface

#: a vertex is covered by a lower ply when its closest point there is this near along the surface (mm)
COVER_MM = 0.5
#: vertices per pair used to tell whether the plybook is on the bare mould
PROBES = 200


def _bbox_overlap(a: np.ndarray, b: np.ndarray, pad: float = 5.0) -> bool:
    return bool(np.all(a.min(0) - pad <= b.max(0)) and np.all(b.min(0) - pad <= a.max(0)))


def _covered(surf: TriSurface, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    q, face, h = surf.project(pts)
    along = np.sqrt(np.maximum(np.einsum("ij,ij->i", pts - q, pts - q) - h * h, 0.0))
    return along < COVER_MM, q, face, h


def is_on_bare_mould(plies: Sequence, surfaces: list[TriSurface]) -> bool:
    """True when some plies overlap and every overlapping pair coincides (within a quarter thickness).

    The offset of a pair is measured both ways (upper over lower, lower over upper) and halved, so
    that the chord sag of each mesh's faces under a convex surface cancels.
    """
    seen = False
    order = sorted(range(len(plies)), key=lambda k: plies[k].sequence)
    for a, i in enumerate(order):
        for j in order[:a]:
            p, q = plies[i], plies[j]
            if not _bbox_overlap(p.vertices, q.vertices):
                continue
            pick = np.unique(np.linspace(0, len(p.vertices) - 1, min(len(p.vertices), PROBES)).astype(int))
            cov, _q, _f, h = _covered(surfaces[j], p.vertices[pick])
            if cov.sum() < 3 or np.median(np.abs(h[cov])) > 2.0 * (p.thickness_mm + q.thickness_mm) + 1.0:
                continue  # not overlapping on the surface
            pick_q = np.unique(np.linspace(0, len(q.vertices) - 1, min(len(q.vertices), PROBES)).astype(int))
            cov_q, _q2, _f2, h_q = _covered(surfaces[i], q.vertices[pick_q])
            if cov_q.sum() < 3:
                continue
            seen = True
            offset = (float(np.median(h[cov])) - float(np.median(h_q[cov_q]))) / 2
            if abs(offset) >= 0.25 * min(p.thickness_mm, q.thickness_mm):
                return False
    return seen


def lift_plies(plies: Sequence, tool: TriSurface) -> tuple:
    """The plies lifted by the stack below (see the module rule), as new Ply objects."""
    surfaces = [TriSurface(p.vertices, p.faces) for p in plies]
    if not is_on_bare_mould(plies, surfaces):
        return tuple(plies)
    order = sorted(range(len(plies)), key=lambda k: plies[k].sequence)
    tops: dict[int, np.ndarray] = {}
    out = list(plies)
    for a, i in enumerate(order):
        p = plies[i]
        under = np.zeros(len(p.vertices))
        for j in order[:a]:
            if not _bbox_overlap(p.vertices, plies[j].vertices):
                continue
            cov, q, face, _h = _covered(surfaces[j], p.vertices)
            if not cov.any():
                continue
            tri = surfaces[j].vertices[surfaces[j].faces[face[cov]]]
            w = _barycentric(tri, q[cov])
            top_j = np.einsum("ij,ij->i", w, tops[j][surfaces[j].faces[face[cov]]])
            under[cov] = np.maximum(under[cov], top_j)
        tops[i] = under + p.thickness_mm
        _q, f, _h = tool.project(p.vertices)
        lifted = p.vertices + (under + p.thickness_mm / 2)[:, None] * tool.normals[f]
        out[i] = dataclasses.replace(p, vertices=lifted)
    return tuple(out)


def _barycentric(tri: np.ndarray, p: np.ndarray) -> np.ndarray:
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((v0, v0), (v0, v1), (v1, v1)))
    d20, d21 = np.einsum("ij,ij->i", v2, v0), np.einsum("ij,ij->i", v2, v1)
    den = np.where(np.abs(d00 * d11 - d01 * d01) > 1e-18, d00 * d11 - d01 * d01, 1e-18)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.clip(np.column_stack([1 - v - w, v, w]), 0.0, 1.0)
