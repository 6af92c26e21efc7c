"""Trimming a draped net at the tool's boundary: real outlines reach the mould's edge and are cut there.

A net built with ``virtual=True`` goes on past the tool's open edges and over its holes; each node is
on the tool or not. A cell with all four corners on the tool is kept, one with none is cut away, and a
cell with both is cut along the tool's boundary. The boundary inside such a cell is the zero line of
the signed distance to the tool's open edges (+ on the tool, - off it), interpolated linearly on the
cell's two triangles (corner (0, 0) to (1, 1) diagonal): exact where the distance is linear, and for a
convex curved edge (a circular hole of radius r) the cut lies inside the hole by at most
s^2 / (4 (r - s)) for a cell of side s (the linear interpolation error on a right triangle of legs s,
whose circumradius is s / sqrt 2, with the distance's curvature at most 1 / (r - s)).

The trimmed flat pattern is the outline minus the cut-away part, in the net's coordinates mapped back
to the flat: so the cut shape is read off the draped boundary, as a drape tool gives it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from ..base.errors import InputError
from ..geometry.surface import TriSurface

#: a piece left over by trimming that is smaller than this share of the ply is cut away with the rest
SLIVER_SHARE = 0.01
#: regions listed in the report, largest first
MAX_REGIONS = 8


@dataclass(frozen=True)
class TrimRegion:
    """One connected piece of the flat pattern cut away at the tool's edge: its area and where it is."""

    area_mm2: float
    flat_uv: tuple[float, float]  # a point inside it in the flat pattern (mm)
    world_mm: tuple[float, float, float]  # that point on the net (past the tool's edge: virtual), mm


@dataclass(frozen=True)
class Trim:
    """What trimming at the tool's boundary took off the flat outline."""

    cells: int  # net cells of the outline that leave the tool (wholly or in part)
    area_mm2: float  # flat area cut away
    regions: tuple[TrimRegion, ...]  # largest first

    def to_json(self) -> dict:
        return {
            "cells": self.cells,
            "area_mm2": round(self.area_mm2, 1),
            "regions": [
                {
                    "area_mm2": round(r.area_mm2, 1),
                    "flat_uv_mm": [round(c, 1) for c in r.flat_uv],
                    "world_mm": [round(c, 1) for c in r.world_mm],
                }
                for r in self.regions
            ],
        }


class Net(Protocol):
    """The net as trimming reads it (core.drape.net.Net)."""

    xyz: np.ndarray
    i0: int
    j0: int
    step: float
    origin_uv: np.ndarray
    warp_uv: np.ndarray

    @property
    def weft_uv(self) -> np.ndarray: ...

    @property
    def on_tool(self) -> np.ndarray: ...

    def uv_of(self, g: np.ndarray) -> np.ndarray: ...


def _rim_distance(rim: np.ndarray, pts: np.ndarray, spacing: float) -> np.ndarray:
    """Distance of each point to the nearest open edge (exact among the edges near it)."""
    if not len(rim):
        return np.full(len(pts), np.inf)
    a, ab = rim[:, 0], rim[:, 1] - rim[:, 0]
    n = np.maximum(1, np.ceil(np.linalg.norm(ab, axis=1) / spacing).astype(int))
    seg = np.repeat(np.arange(len(rim)), n + 1)
    t = np.concatenate([np.arange(k + 1) / k for k in n])
    dense = a[seg] + t[:, None] * ab[seg]
    k = min(8, len(dense))
    _d, cand = cKDTree(dense).query(pts, k=k)
    cand = seg[np.asarray(cand).reshape(len(pts), k)]
    ca, cab = a[cand], ab[cand]
    tt = np.clip(np.einsum("nkj,nkj->nk", pts[:, None] - ca, cab) / np.einsum("nkj,nkj->nk", cab, cab), 0, 1)
    return np.linalg.norm(pts[:, None] - (ca + tt[..., None] * cab), axis=2).min(axis=1)


def _negative_part(corners: np.ndarray, f: np.ndarray) -> list[tuple[float, float]]:
    """The part of a triangle (grid coordinates) where the linear field ``f`` is negative."""
    out: list[tuple[float, float]] = []
    for k in range(3):
        pa, pb, fa, fb = corners[k], corners[(k + 1) % 3], f[k], f[(k + 1) % 3]
        if fa < 0:
            out.append((float(pa[0]), float(pa[1])))
        if (fa < 0) != (fb < 0):
            t = fa / (fa - fb)
            out.append((float(pa[0] + t * (pb[0] - pa[0])), float(pa[1] + t * (pb[1] - pa[1]))))
    return out


def _to_grid(net: Net) -> list[float]:
    """Affine map flat (u, v) -> grid (i, j), as shapely's [a, b, d, e, xoff, yoff]."""
    w, t, s = net.warp_uv, net.weft_uv, net.step
    o = net.origin_uv
    return [w[0] / s, w[1] / s, t[0] / s, t[1] / s, net.i0 - (o @ w) / s, net.j0 - (o @ t) / s]


def _to_flat(net: Net) -> list[float]:
    w, t, s = net.warp_uv, net.weft_uv, net.step
    o = net.origin_uv - s * (net.i0 * w + net.j0 * t)
    return [s * w[0], s * t[0], s * w[1], s * t[1], o[0], o[1]]


def bilinear(
    x: np.ndarray, g: np.ndarray, ci: np.ndarray | None = None, cj: np.ndarray | None = None
) -> np.ndarray:
    """Net node positions ``x`` interpolated at net coordinates ``g`` in the cells ``(ci, cj)``
    (default: the cells ``g`` falls in), clipped to the net."""
    ci = np.floor(g[:, 0]).astype(int) if ci is None else ci
    cj = np.floor(g[:, 1]).astype(int) if cj is None else cj
    ci = np.clip(ci, 0, x.shape[0] - 2)
    cj = np.clip(cj, 0, x.shape[1] - 2)
    fu, fv = (g[:, 0] - ci)[:, None], (g[:, 1] - cj)[:, None]
    return (
        (1 - fu) * (1 - fv) * x[ci, cj]
        + fu * (1 - fv) * x[ci + 1, cj]
        + (1 - fu) * fv * x[ci, cj + 1]
        + fu * fv * x[ci + 1, cj + 1]
    )


def _polygons(geom: BaseGeometry) -> list[Polygon]:
    if isinstance(geom, Polygon):
        return [] if geom.is_empty else [geom]
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon) and not g.is_empty]


def trim_to_tool(surface: TriSurface, outline: Polygon, net: Net, where: str) -> tuple[Polygon, Trim]:
    """The outline cut at the tool's boundary (flat, mm) and what was cut (cells, area, where)."""
    from shapely import affinity

    x = net.xyz
    finite = np.all(np.isfinite(x), axis=2)
    on = net.on_tool & finite
    corners_on = np.stack([on[:-1, :-1], on[1:, :-1], on[1:, 1:], on[:-1, 1:]])
    corners_fin = np.stack([finite[:-1, :-1], finite[1:, :-1], finite[1:, 1:], finite[:-1, 1:]])
    n_on = corners_on.sum(axis=0)
    g_outline = affinity.affine_transform(outline, _to_grid(net))
    i_lo, j_lo, i_hi, j_hi = g_outline.bounds
    span = np.zeros(n_on.shape, bool)
    span[
        max(0, int(np.floor(i_lo))) : int(np.ceil(i_hi)), max(0, int(np.floor(j_lo))) : int(np.ceil(j_hi))
    ] = True
    _refuse_locked(net, g_outline, span & (n_on > 0) & ~corners_fin.all(axis=0), where)
    off = span & (n_on == 0)
    cut_cells = _cut_cells(surface, net, on, span & (n_on > 0) & (n_on < 4))
    pieces = _off_runs(off) + cut_cells
    if not pieces:
        return outline, Trim(0, 0.0, ())
    removed = shapely.union_all(pieces)
    cut = g_outline.intersection(removed)
    if cut.area <= 1e-9:
        return outline, Trim(0, 0.0, ())
    whole = np.array(
        [shapely.box(i, a, i + 1, a + 1) for i, a in zip(*np.nonzero(off), strict=True)], dtype=object
    )
    cells = int(np.sum(shapely.area(shapely.intersection(whole, g_outline)) > 1e-9)) if len(whole) else 0
    if cut_cells:
        part = np.array(cut_cells, dtype=object)
        cells += int(np.sum(shapely.area(shapely.intersection(part, g_outline)) > 1e-9))
    trimmed = affinity.affine_transform(_one_piece(g_outline.difference(removed), net, where), _to_flat(net))
    return trimmed, Trim(cells, float(outline.area - trimmed.area), _regions(net, cut))


def _refuse_locked(net: Net, g_outline: Polygon, locked: np.ndarray, where: str) -> None:
    """A cell of the outline with a corner on the tool and one not computed: the net locked there."""
    if not locked.any():
        return
    ci, cj = np.nonzero(locked)
    boxes = shapely.box(ci, cj, ci + 1, cj + 1)
    hit = shapely.area(shapely.intersection(boxes, g_outline)) > 1e-9
    if hit.any():
        k = int(np.flatnonzero(hit)[0])
        u, v = net.uv_of(np.array([[ci[k] + 0.5, cj[k] + 0.5]]))[0]
        raise InputError(
            f"{where}: the net locks (cells sheared flat) on the tool near flat point ({u:.0f}, {v:.0f}) "
            "mm: trimming cuts only at the tool's edge; move the seed or change the fibre direction"
        )


def _off_runs(off: np.ndarray) -> list[Polygon]:
    """Whole cells off the tool (grid units), merged into runs along j."""
    pieces: list[Polygon] = []
    for i in np.flatnonzero(off.any(axis=1)):
        row = np.concatenate([[False], off[i], [False]]).astype(np.int8)
        d = np.diff(row)
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
            pieces.append(shapely.box(i, a, i + 1, b))
    return pieces


def _cut_cells(surface: TriSurface, net: Net, on: np.ndarray, mixed: np.ndarray) -> list[Polygon]:
    """The part off the tool of each cell with corners on and off it: its two triangles cut where the
    signed distance to the tool's rim (positive on the tool) changes sign."""
    mi, mj = np.nonzero(mixed)
    cells: list[Polygon] = []
    if not len(mi):
        return cells
    idx = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    ni = (mi[:, None] + idx[:, 0]).ravel()
    nj = (mj[:, None] + idx[:, 1]).ravel()
    dist = _rim_distance(surface.open_edges(), net.xyz[ni, nj], net.step / 10)
    f = np.where(on[ni, nj], dist, -dist).reshape(-1, 4)
    for k, (i, j) in enumerate(zip(mi, mj, strict=True)):
        c = np.array([[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1]], float)
        parts = []
        for tri in ((0, 1, 2), (0, 2, 3)):
            ring = _negative_part(c[list(tri)], f[k, list(tri)])
            if len(ring) >= 3 and Polygon(ring).area > 1e-12:
                parts.append(Polygon(ring))
        if parts:
            cells.append(shapely.union_all(parts))
    return cells


def _one_piece(left, net: Net, where: str) -> Polygon:
    """What is left on the tool (grid units), refused unless it is one piece (slivers aside)."""
    kept = _polygons(shapely.make_valid(left))
    if not kept:
        raise InputError(
            f"{where}: the ply lies wholly off the tool from this seed (nothing is left to trim)"
        )
    kept.sort(key=lambda p: -p.area)
    big = [p for p in kept[1:] if p.area > SLIVER_SHARE * kept[0].area]
    if big:
        areas = ", ".join(f"{p.area * net.step**2:.0f}" for p in [kept[0], *big])
        raise InputError(
            f"{where}: trimming at the tool's edge splits the ply into {1 + len(big)} pieces "
            f"({areas} mm2); a ply is one piece: draw one outline per piece"
        )
    return kept[0]


def _regions(net: Net, cut) -> tuple[TrimRegion, ...]:
    """The largest cut regions: area (mm2), a flat point inside and that point on the tool."""
    regions = []
    for p in sorted(_polygons(cut), key=lambda p: -p.area)[:MAX_REGIONS]:
        g = np.asarray(p.representative_point().coords[0])[None]
        w = bilinear(net.xyz, g)[0]
        u, v = net.uv_of(g)[0]
        regions.append(
            TrimRegion(
                float(p.area * net.step**2), (float(u), float(v)), (float(w[0]), float(w[1]), float(w[2]))
            )
        )
    return tuple(regions)
