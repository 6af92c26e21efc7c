"""The shortest time of a motion along a fixed path (a Cartesian line a carried ply must follow).

A PTP may choose its joint path (a straight line in joint space, :mod:`ptp`); a carry may not: the ply
hangs between the grippers, so the flange follows a Cartesian line and the joints follow whatever the
IK gives along it. Its time comes from the joint limits along that path: with the path sampled at
``u_k = k/n`` (joints ``q(u)``, E1 included) and played as ``u = σ(t/T)`` (a rest-to-rest trapezoid of
ramp share ``r``, :class:`ptp.Timed`), each axis moves at ``dq/dt = q'·σ'/T`` and accelerates at
``d²q/dt² = (q''·σ'² + q'·σ'')/T²``. The trapezoid has ``σ' <= 1/(1 - r)`` and ``|σ''| <= 1/(r(1 - r))``,
so per axis ``T >= max|q'| / ((1 - r)·v)`` and ``T² >= (max|q''| / (1 - r)² + max|q'| / (r(1 - r))) / a``.

This is a conservative closed form: it bounds each term by its maximum over the whole path, also where
the largest ``q'`` and ``q''`` do not occur at the same instant, or where ``σ''`` is 0 (the cruise).
Exact for a path linear in ``u`` (one axis moving ``Δ·u``: the trapezoid's own ``1.5Δ/T`` and
``4.5Δ/T²`` at r = 1/3). The derivatives are finite differences of the samples (chord slopes, and the
change of slope per sample step): what keys of the motion at least as far apart as the samples see.
"""

from __future__ import annotations

import math

import numpy as np

from .ptp import Timed


def path_derivatives(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per axis the largest |dq/du| (chord slopes) and |d²q/du²| (change of slope per step) of the
    samples ``q`` ((n+1, axes) at ``u = k/n``)."""
    q = np.asarray(q, float)
    n = len(q) - 1
    if n < 1:
        z = np.zeros(q.shape[1] if q.ndim == 2 else 0)
        return z, z
    slope = np.diff(q, axis=0) * n
    d1 = np.abs(slope).max(axis=0)
    d2 = np.abs(np.diff(slope, axis=0)).max(axis=0) * n if n > 1 else np.zeros(q.shape[1])
    return d1, d2


def path_duration(q: np.ndarray, speeds, accels, shape: Timed) -> float:
    """Shortest duration (s) of the rest-to-rest motion through the samples ``q`` ((n+1, axes) at
    ``u = k/n``, deg and mm) played as ``u = shape.s(t/T)``, within every axis's ``speeds`` and
    ``accels`` (the conservative closed form of the module's docstring)."""
    d1, d2 = path_derivatives(q)
    if not (d1.any() or d2.any()):
        return 0.0
    v, a = np.asarray(speeds, float), np.asarray(accels, float)
    r = shape.ramp
    t_speed = float(np.max(d1 / ((1.0 - r) * v)))
    t_accel = math.sqrt(float(np.max((d2 / (1.0 - r) ** 2 + d1 / (r * (1.0 - r))) / a)))
    return max(t_speed, t_accel)
