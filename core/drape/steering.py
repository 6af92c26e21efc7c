"""Seed curves (steering): the warp generator of the net laid along a fibre path drawn on the tool.

Drape tools let the engineer steer the fibres: instead of the geodesic from the seed, the warp
generator follows a given curve (a polyline on the tool), its nodes one net step apart along it (each
the first point of the curve at chord distance ``step`` from the last, then on the surface); the
rest of the net closes on it as usual, so the warp fibres beside it follow it as far as the fabric's
kinematics let them. Past the curve's ends the generator goes on as a geodesic.
"""

from __future__ import annotations

import numpy as np

from ..base.errors import InputError
from ..geometry.surface import TriSurface

#: a seed curve must pass this near the seed point (mm, or 5 % of the step if more)
CURVE_TO_SEED_MM = 2.0


def _closest_on_polyline(pts: np.ndarray, p: np.ndarray) -> tuple[int, float, float]:
    """Segment index, parameter and distance of the polyline point nearest ``p``."""
    a, ab = pts[:-1], np.diff(pts, axis=0)
    t = np.clip(np.einsum("kj,kj->k", p - a, ab) / np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-18), 0, 1)
    d = np.linalg.norm(a + t[:, None] * ab - p, axis=1)
    k = int(np.argmin(d))
    return k, float(t[k]), float(d[k])


def _walk(pts: np.ndarray, k: int, t: float, start: np.ndarray, h: float, n: int) -> list[np.ndarray]:
    """Up to ``n`` points along the polyline from (segment k, parameter t), each at chord ``h`` from the
    last (the first crossing of the sphere about it); fewer where the curve ends."""
    out: list[np.ndarray] = []
    cur = start
    while len(out) < n and k < len(pts) - 1:
        a, b = pts[k], pts[k + 1]
        ab = b - a
        # |a + u ab - cur|^2 = h^2, u in [t, 1]: the larger root is where the curve leaves the sphere
        qa, qb, qc = ab @ ab, 2 * ab @ (a - cur), (a - cur) @ (a - cur) - h * h
        disc = qb * qb - 4 * qa * qc
        u = (-qb + np.sqrt(disc)) / (2 * qa) if disc >= 0 and qa > 0 else -1.0
        if t - 1e-12 <= u <= 1.0:
            cur = a + u * ab
            out.append(cur)
            t = u
        else:
            k, t = k + 1, 0.0
    return out


def warp_along_curve(
    surface: TriSurface,
    curve: np.ndarray,
    seed: np.ndarray,
    direction: np.ndarray,
    h: float,
    n: int,
    where: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two warp arms of the net along ``curve`` from ``seed``: (forward, backward) nodes, (n + 1, 3)
    each (NaN past the curve's end, where the caller goes on geodesically), and the warp direction at
    the seed (the curve's tangent, oriented along ``direction``)."""
    pts = np.asarray(curve, float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise InputError(f"{where}: the seed curve needs at least two [x, y, z] points")
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    pts = pts[keep]
    if len(pts) < 2:
        raise InputError(f"{where}: the seed curve's points all coincide")
    k, t, dist = _closest_on_polyline(pts, seed)
    if dist > max(CURVE_TO_SEED_MM, 0.05 * h):
        raise InputError(
            f"{where}: the seed curve passes {dist:.1f} mm from the seed point; draw it through the seed"
        )
    tangent = pts[k + 1] - pts[k]
    if tangent @ direction < 0:
        pts, k, t = pts[::-1].copy(), len(pts) - 2 - k, 1.0 - t
        tangent = -tangent
    start = pts[k] + t * (pts[k + 1] - pts[k])
    arms = []
    for path, kk, tt in ((pts, k, t), (pts[::-1].copy(), len(pts) - 2 - k, 1.0 - t)):
        nodes = _walk(path, kk, tt, start, h, n)
        arm = np.full((n + 1, 3), np.nan)
        arm[0] = seed
        if nodes:
            on, _f, _h = surface.project(np.array(nodes))
            arm[1 : 1 + len(nodes)] = on
        arms.append(arm)
    return arms[0], arms[1], tangent / np.linalg.norm(tangent)
