"""The time-optimal way along a fixed joint path within every axis's speed and acceleration.

A lone robot's carry follows a Cartesian line (its ply hangs from the bar), so its joints follow the IK
along it; near a straight wrist (A5 close to 0) A4 and A6 turn fast in opposite senses for a small turn
of the pads. One trapezoid for the whole path (:func:`core.robot.pathtime.path_duration`) has to be slow
enough for that swing everywhere; this profile slows down only where the joints need it.

The method is the reachability analysis of time-optimal path parameterisation (TOPP-RA: Pham and Pham,
"A New Approach to Time-Optimal Path Parameterization Based on Reachability Analysis", IEEE T-RO 34(3),
2018), on the path sampled at ``0 = s_0 < s_1 < ... < s_N = 1`` (denser where the joints turn fast): ``x = ṡ²``
at each sample, ``u = s̈`` constant between two samples (``x_{i+1} = x_i + 2u(s_{i+1} - s_i)``), each axis ``j`` bound by ``|q'_j|·sqrt(x) <= v_j`` and
``|q'_j·u + q''_j·x| <= a_j`` (``q'``, ``q''`` central differences on the uneven grid). A backward pass gives each sample's
largest ``x`` from which the path can still stop at its end; a forward pass then accelerates as hard as
the constraints and that bound allow. Both limits are linear in (x, u), so each sample's set is an
interval, its end the top vertex of a two-variable linear programme. Exact for the samples; between them the joints are the samples' chords,
which the keys of the rig see no more sharply when the samples are at least as dense as the keys.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PathProfile:
    """``s(t)`` over the path: at sample ``i`` the path position ``s[i]``, the time ``t[i]`` and the path
    speed squared ``x[i]``, constant path acceleration between samples; ``duration`` = ``t[-1]``."""

    s: np.ndarray  # (N + 1,) 0 .. 1
    t: np.ndarray  # (N + 1,)
    x: np.ndarray  # (N + 1,)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def shares(self, tau: np.ndarray) -> np.ndarray:
        """``s`` (0..1) at the fractions ``tau`` of the duration: the profile stretched to any longer
        duration keeps every limit (speeds scale by 1/k, accelerations by 1/k²)."""
        n = len(self.t) - 1
        if n < 1 or self.duration <= 0.0:
            return np.clip(np.asarray(tau, float), 0.0, 1.0)
        t = np.clip(np.asarray(tau, float), 0.0, 1.0) * self.duration
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, n - 1)
        h = self.s[i + 1] - self.s[i]
        u = (self.x[i + 1] - self.x[i]) / (2.0 * h)
        dt = t - self.t[i]
        return np.minimum(self.s[i] + np.sqrt(self.x[i]) * dt + 0.5 * u * dt * dt, self.s[i + 1])


def _derivatives(q: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dq/ds and d²q/ds² at every sample of the uneven grid ``s`` (the ends: their neighbours')."""
    d1 = np.gradient(q, s, axis=0)
    d2 = np.zeros_like(q)
    if len(s) >= 3:
        h0, h1 = np.diff(s)[:-1, None], np.diff(s)[1:, None]
        d2[1:-1] = 2.0 * ((q[2:] - q[1:-1]) / h1 - (q[1:-1] - q[:-2]) / h0) / (h0 + h1)
        d2[0], d2[-1] = d2[1], d2[-2]
    return d1, d2


def _u_range(d1: np.ndarray, d2: np.ndarray, a: np.ndarray, x: float) -> tuple[float, float]:
    """The path accelerations allowed at a sample with path speed² ``x`` (lo > hi: none)."""
    lo, hi = -np.inf, np.inf
    c = d2 * x
    moving = np.abs(d1) > 1e-12
    if np.any(~moving & (np.abs(c) > a)):
        return 1.0, -1.0
    p = d1[moving]
    b1, b2 = (-a[moving] - c[moving]) / p, (a[moving] - c[moving]) / p
    lo = max(lo, float(np.max(np.minimum(b1, b2)))) if len(p) else lo
    hi = min(hi, float(np.min(np.maximum(b1, b2)))) if len(p) else hi
    return lo, hi


@functools.cache
def _pairs(rows: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(rows, 1)``, made once a size (read-only, shared)."""
    i, j = np.triu_indices(rows, 1)
    i.flags.writeable = j.flags.writeable = False
    return i, j


class _Vertices:
    """The backward pass's linear programme in (x, u) at every sample: the largest ``x`` with some ``u``
    that keeps every axis's acceleration, ``x <= cap`` and lands the next sample in ``[0, hi_next]``,
    solved at its vertices (every pair of constraint lines, the feasible intersections; (0, 0) is always
    feasible). All but the one ``hi_next``-dependent row (``2K + 2``: ``x + 2hu <= hi_next``) is worked
    out for all samples at once (the rows, the pairs' determinants, the vertices of the other pairs and
    the products of that row's pairs that do not hold ``hi_next``: elementwise the same operations as
    one sample at a time, so the same bits; 10 000 samples a 120-ply export); :meth:`largest_x` adds
    ``hi_next`` and tests the vertices with one sample's product, since each sample needs the answer of
    the one after it."""

    def __init__(self, d1: np.ndarray, d2: np.ndarray, a: np.ndarray, cap: np.ndarray, h: np.ndarray) -> None:
        n, k = d1.shape
        one, zero = np.ones(n), np.zeros(n)
        self.m = m = np.empty((n, 2 * k + 4, 2))  # rows [cx, cu] . (x, u) <= b, a sample's (2K + 4, 2)
        m[:, :k, 0], m[:, :k, 1] = d2, d1
        m[:, k : 2 * k, 0], m[:, k : 2 * k, 1] = -d2, -d1
        m[:, 2 * k :, 0] = np.column_stack([one, -one, one, -one])
        m[:, 2 * k :, 1] = np.column_stack([zero, zero, 2.0 * h, -2.0 * h])
        self.b = b = np.empty((n, 2 * k + 4))
        b[:, : 2 * k] = np.concatenate([a, a])
        b[:, 2 * k :] = np.column_stack([cap, zero, zero, zero])  # hi_next (row 2K + 2) set per sample
        self.row = r = 2 * k + 2
        i, j = _pairs(2 * k + 4)
        m0, m1 = m[:, :, 0], m[:, :, 1]
        det = m0[:, i] * m1[:, j] - m1[:, i] * m0[:, j]
        self.ok = np.abs(det) > 1e-15
        with np.errstate(divide="ignore", invalid="ignore"):
            self.x = (b[:, i] * m1[:, j] - m1[:, i] * b[:, j]) / det
            self.u = (m0[:, i] * b[:, j] - b[:, i] * m0[:, j]) / det
        self.tol = 1e-9 * (1.0 + np.abs(b))
        # the row's pairs: (row, j) with x = (hi b1 - b2) / det, u = (m_r0 b_j - hi m_j0) / det, and
        # (i, row) with x = (b_i m_r1 - m_i1 hi) / det, u = (m_i0 hi - b_i m_r0) / det; written as
        # (hi P - Q) / det and (hi R - S) / det (a negated product or difference: exactly)
        first, second = np.flatnonzero(i == r), np.flatnonzero(j == r)
        jf, is_ = j[first], i[second]
        self.pairs = np.concatenate([first, second])
        self.px = np.concatenate([m1[:, jf], -m1[:, is_]], axis=1)
        self.qx = np.concatenate([m1[:, [r]] * b[:, jf], -(b[:, is_] * m1[:, [r]])], axis=1)
        self.pu = np.concatenate([-m0[:, jf], m0[:, is_]], axis=1)
        self.qu = np.concatenate([-(m0[:, [r]] * b[:, jf]), b[:, is_] * m0[:, [r]]], axis=1)
        self.det = det[:, self.pairs]

    def largest_x(self, s: int, hi_next: float) -> float:
        """The largest ``x`` at sample ``s`` (its row of the arrays) for the next one's ``hi_next``."""
        m, ok, det, pairs = self.m[s], self.ok[s], self.det[s], self.pairs
        b = self.b[s].copy()
        b[self.row] = hi_next
        x, u = self.x[s].copy(), self.u[s].copy()
        x[pairs] = (hi_next * self.px[s] - self.qx[s]) / det
        u[pairs] = (hi_next * self.pu[s] - self.qu[s]) / det
        x, u = x[ok], u[ok]
        slack = m @ np.array((x, u)) - b[:, None]
        tol = self.tol[s].copy()
        tol[self.row] = 1e-9 * (1.0 + abs(hi_next))
        feasible = (slack <= tol[:, None]).all(axis=0)
        return float(max(0.0, x[feasible].max())) if feasible.any() else 0.0


def profile(q, speeds, accels, s=None) -> PathProfile:
    """The time-optimal rest-to-rest :class:`PathProfile` along the samples ``q`` ((N + 1, axes), deg
    and mm) at path positions ``s`` (increasing from 0 to 1; default ``i/N``) within ``speeds`` and
    ``accels`` per axis."""
    q = np.asarray(q, float)
    n = len(q) - 1
    s = np.linspace(0.0, 1.0, max(n, 0) + 1) if s is None else np.asarray(s, float)
    if n < 1 or not np.any(np.abs(np.diff(q, axis=0)) > 0.0):
        return PathProfile(s, np.zeros(max(n, 0) + 1), np.zeros(max(n, 0) + 1))
    v, a = np.asarray(speeds, float), np.asarray(accels, float)
    h = np.diff(s)
    d1, d2 = _derivatives(q, s)
    with np.errstate(divide="ignore"):
        cap = np.min(np.where(np.abs(d1) > 1e-12, (v / np.abs(d1)) ** 2, np.inf), axis=1)
    cap = np.where(np.isfinite(cap), cap, 1e12)
    hi = np.zeros(n + 1)  # the largest x at each sample from which the path still stops at its end
    lp = _Vertices(d1[1:n], d2[1:n], a, cap[1:n], h[1:n])  # row i - 1: sample i
    with np.errstate(divide="ignore", invalid="ignore"):  # a pair without a vertex (det 0) is not used
        for i in range(n - 1, 0, -1):
            hi[i] = lp.largest_x(i - 1, float(hi[i + 1]))
    x = np.zeros(n + 1)
    moving = (np.abs(d1) > 1e-12).all(axis=1)
    for i in range(n - 1):
        if moving[i]:  # _u_range's top with every axis moving: the same operations on all of them
            c = d2[i] * x[i]
            uhi = min(np.inf, float(np.maximum((-a - c) / d1[i], (a - c) / d1[i]).min()))
        else:
            _, uhi = _u_range(d1[i], d2[i], a, x[i])
        x[i + 1] = max(0.0, min(hi[i + 1], x[i] + 2.0 * h[i] * uhi))
    rs = np.sqrt(x)
    den = rs[:-1] + rs[1:]
    dt = np.where(den > 0, 2.0 * h / np.where(den > 0, den, 1.0), 0.0)
    return PathProfile(s, np.concatenate([[0.0], np.cumsum(dt)]), x)
