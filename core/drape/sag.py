"""Predicted sag of a ply while carried: a gripper option's verdict before anything is simulated.

The simulation calls a ply failed when its free cloth hangs more than the cell's ``max_sag_mm`` below
the plane of its pads while carried (grippers too close, docs/simulation.md). This module predicts that
drop from the option's footprints on the flat pattern and the material's Peirce bending length ``c``
(``core.drape.mechanics``), so the analysis can leave out options that will sag when a ply has better ones.

Model (each assumption an over- or under-estimate named in docs/analysis.md, *Predicted sag*):

* The pads hold their footprints flat and level while carried (the snake pads only bend to the mould
  as they descend). A pad holds only the cloth under it: its footprint clipped to the outline (a pad
  reaching past a tapering edge clamps nothing there). The convex hull of the held footprints is the
  *held region*: between two pads at their flat distance the cloth is inextensible and taut, so it
  does not sag.
* Free cloth beyond the held region is a heavy cantilever clamped horizontally at the region's edge:
  the ply's worst point is the outline point farthest from the region (straight-line distance on the
  flat pattern), and it drops ``cantilever_tip_drop(d, c)``. A 1-D strip: plate stiffening and the
  twist at corners are ignored.
* Between two neighbouring pads whose centres come closer than their flat distance while carried
  (the chord), the span hangs as a loop clamped level at both pad edges: ``held_loop_sag`` of the free
  length (flat distance minus the pads' extents) at the free chord. Cloth beside that span cantilevers
  from the sagging span, so there the two drops add.
* The carried chord is the distance of the drop points, except for a ply wrapped round the mould
  (drop normals ``WRAP_MIN_DEG`` or more apart): a real cell carries it flat and lays it crown first,
  the pads ``WRAP_SLACK`` closer than the flat distance so it is never pulled taut (the simulation's
  ``core.motion.timeline`` does the same with the same numbers).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import Polygon

from .mechanics import cantilever_tip_drop, held_loop_sag

WRAP_MIN_DEG = 60.0  # drops this far apart round the mould are carried flat and laid crown first
WRAP_SLACK = 0.03  # ... with the pads this fraction of their flat distance closer than it
SAMPLE_MM = 5.0  # outline points this far apart at most (the farthest point lies between vertices)


@dataclass(frozen=True)
class Pad:
    """One footprint while carried: where it holds the flat pattern and where it drops (world mm)."""

    footprint: Polygon  # on the flat pattern (uv mm)
    center_uv: np.ndarray
    drop_mm: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class CarriedSag:
    """The predicted drop below the pads (mm) and what it comes from."""

    sag_mm: float
    overhang_mm: float  # longest free cloth beyond the held region
    overhang_sag_mm: float
    span_sag_mm: float  # worst loop between two pads (0 for one pad or pads at their flat distance)
    chord_ratio: float | None  # carried chord / flat distance of the worst span (None for one pad)


# below this slack a held span takes the clamped Euler mode's sag (2/π)√(ℓ·δ): 0..4.7 % above the
# elastica (held_loop_sag, measured for spans 0.5..2.5 m, c 20..120 mm), without a boundary-value solve
TAUT_SLACK = 0.05


@lru_cache(maxsize=1)
def cantilever_table() -> tuple[np.ndarray, np.ndarray]:
    """Tip drop / c of the heavy cantilever against its length / c, for overhangs up to ~14 c.

    The same elastica as ``core.drape.mechanics.cantilever`` (``θ'' = (L − s) cos θ`` in units of c), shot
    from the free end: there ``θ' = 0`` and the tip angle is the one parameter, so integrating towards the
    clamp (RK4, all tip angles at once) until the tangent is level gives one (length, drop) pair per tip
    angle. One vectorised sweep (~0.1 s) instead of a boundary-value solve per overhang.
    """
    tip = np.concatenate(
        [-(np.pi / 2) * (1 - np.geomspace(1e-15, 0.5, 200)), -(np.pi / 2) * np.geomspace(1e-6, 0.5, 200)]
    )
    th, dth, y = tip.copy(), np.zeros_like(tip), np.zeros_like(tip)
    lam, drop = np.full_like(tip, np.nan), np.full_like(tip, np.nan)
    h, r = 0.02, 0.0

    def f(r, th, dth):
        return dth, r * np.cos(th), -np.sin(th)

    while r < 30.0 and np.isnan(lam).any():
        k1 = f(r, th, dth)
        k2 = f(r + h / 2, th + h / 2 * k1[0], dth + h / 2 * k1[1])
        k3 = f(r + h / 2, th + h / 2 * k2[0], dth + h / 2 * k2[1])
        k4 = f(r + h, th + h * k3[0], dth + h * k3[1])
        step = [h / 6 * (a + 2 * b + 2 * c + d) for a, b, c, d in zip(k1, k2, k3, k4, strict=True)]
        th2, dth2, y2 = th + step[0], dth + step[1], y + step[2]
        level = np.isnan(lam) & (th2 >= 0.0)  # the clamp: the tangent is level here
        u = -th[level] / (th2[level] - th[level])
        lam[level] = r + u * h
        drop[level] = y[level] + u * (y2[level] - y[level])
        th, dth, y, r = th2, dth2, y2, r + h
    ok = ~np.isnan(lam)
    lam, idx = np.unique(lam[ok], return_index=True)
    return lam, drop[ok][idx]


@lru_cache(maxsize=4096)
def _tip_drop_long_mm(length_mm: int, c_tenth_mm: int) -> float:
    try:
        return 1e3 * cantilever_tip_drop(length_mm * 1e-3, c_tenth_mm * 1e-4)
    except RuntimeError:  # no converged elastica: the strip hangs straight down at most
        return float(length_mm)


@lru_cache(maxsize=4096)
def _loop_sag_mm(length_mm: int, chord_mm: int, c_tenth_mm: int) -> float:
    if chord_mm >= length_mm:
        return 0.0
    if length_mm - chord_mm < TAUT_SLACK * length_mm:  # nearly taut: the shape is set by the slack alone
        return 2.0 / math.pi * math.sqrt(length_mm * (length_mm - chord_mm))
    try:
        return 1e3 * held_loop_sag(length_mm * 1e-3, chord_mm * 1e-3, c_tenth_mm * 1e-4)
    except (RuntimeError, ValueError):  # the two straight halves of a strip that cannot bend: an upper bound
        return math.sqrt(max((length_mm / 2) ** 2 - (chord_mm / 2) ** 2, 0.0))


def tip_drop_mm(overhang_mm: float, bending_length_mm: float) -> float:
    """Tip drop (mm) of a heavy cantilever ``overhang_mm`` long clamped level (bending length in mm)."""
    if overhang_mm <= 0:
        return 0.0
    lam, drop = cantilever_table()
    x = overhang_mm / bending_length_mm
    if x <= lam[0]:  # small deflection: w L⁴ / (8 B)
        return overhang_mm**4 / (8.0 * bending_length_mm**3)
    if x <= lam[-1]:
        return float(np.interp(x, lam, drop)) * bending_length_mm
    return _tip_drop_long_mm(round(overhang_mm), round(bending_length_mm * 10))


def loop_sag_mm(length_mm: float, chord_mm: float, bending_length_mm: float) -> float:
    """Mid-span sag (mm) of a strip ``length_mm`` long held level at both ends ``chord_mm`` apart."""
    if chord_mm <= 0:
        return length_mm / 2
    return _loop_sag_mm(round(length_mm), round(chord_mm), round(bending_length_mm * 10))


def carried_chords(pads: Sequence[Pad]) -> list[float]:
    """Carried distance of each neighbouring pair of pads (pads in order along the span)."""
    normals = np.array([p.normal for p in pads], float)
    cos = np.clip(normals @ normals.T, -1.0, 1.0)
    wrap = len(pads) >= 2 and math.degrees(math.acos(float(cos.min()))) >= WRAP_MIN_DEG
    out = []
    for a, b in zip(pads, pads[1:], strict=False):
        flat = float(np.linalg.norm(b.center_uv - a.center_uv))
        chord = (1.0 - WRAP_SLACK) * flat if wrap else float(np.linalg.norm(b.drop_mm - a.drop_mm))
        out.append(min(chord, flat))
    return out


def predict_carried_sag(outline: Polygon, pads: Sequence[Pad], bending_length_mm: float) -> CarriedSag:
    """The largest drop of free cloth below the pads while carried (see the module docstring)."""
    if not pads:
        raise ValueError("an option holds its ply with at least one pad")
    c = bending_length_mm
    fps = {id(p): held_footprint(outline, p.footprint) for p in pads}
    held = shapely.convex_hull(shapely.union_all(list(fps.values())))
    ring = shapely.segmentize(outline.exterior, SAMPLE_MM)
    pts = shapely.points(np.asarray(ring.coords))
    dist = np.asarray(shapely.distance(held, pts), float)
    overhang = float(dist.max()) if dist.size else 0.0
    overhang_sag = tip_drop_mm(overhang, c)
    sag, span_sag, ratio = overhang_sag, 0.0, None
    axis = pads[-1].center_uv - pads[0].center_uv
    if len(pads) >= 2 and np.linalg.norm(axis) > 1e-9:  # pads on one spot hold no span
        axis = axis / np.linalg.norm(axis)
        order = sorted(pads, key=lambda p: float(p.center_uv @ axis))
        along = np.asarray(ring.coords) @ axis
        for a, b, chord in zip(order, order[1:], carried_chords(order), strict=False):
            flat = float(np.linalg.norm(b.center_uv - a.center_uv))
            ext = [_extent(fps[id(p)], axis) for p in (a, b)]
            inner = 0.5 * (ext[0] + ext[1])  # the pads' own halves along the span are held
            loop = loop_sag_mm(flat - inner, chord - inner, c)
            lo, hi = float(a.center_uv @ axis), float(b.center_uv @ axis)
            beside = dist[(along > lo) & (along < hi)]
            side = tip_drop_mm(float(beside.max()), c) if beside.size else 0.0
            if ratio is None or loop > span_sag:
                span_sag, ratio = loop, chord / flat
            sag = max(sag, loop + side)
    return CarriedSag(sag, overhang, overhang_sag, span_sag, ratio)


def held_footprint(outline: Polygon, footprint: Polygon) -> Polygon:
    """The cloth a pad holds: its footprint on the ply (a pad reaching past the outline holds nothing
    there, so the clamp of the cloth beyond it is the outline's edge under the pad, not the pad's end)."""
    on = shapely.intersection(footprint, outline)
    return footprint if on.is_empty or on.area <= 0 else on


SUSTAIN_S = 2.5  # process seconds a carried sag must last to count (the simulation's sag_mm)


def sustained_sag(series: Sequence[float], window: int) -> float:
    """The largest drop that lasts: the maximum over the carry of the median of ``window`` consecutive
    per-frame drops (all of them when the carry is shorter).

    The simulation's verdict asks whether the pads hold the ply's shape (statics): a drop that lasts half
    the window counts in full, while a one- or two-frame swing of the cloth about its static shape (the
    20 ms cloth's lightly damped modes, kicked by the keyed motion, docs/simulation.md) does not.
    """
    x = np.asarray(series, float)
    if x.size == 0:
        return 0.0
    w = max(1, min(int(window), x.size))
    return float(max(np.median(x[i : i + w]) for i in range(x.size - w + 1)))


def _extent(footprint: Polygon, axis: np.ndarray) -> float:
    t = np.asarray(footprint.exterior.coords) @ axis
    return float(t.max() - t.min())


__all__ = [
    "cantilever_table",
    "held_footprint",
    "WRAP_MIN_DEG",
    "WRAP_SLACK",
    "Pad",
    "CarriedSag",
    "carried_chords",
    "loop_sag_mm",
    "predict_carried_sag",
    "SUSTAIN_S",
    "sustained_sag",
    "tip_drop_mm",
]
