"""Cross products and norms of 3-vectors with numpy's own arithmetic but without its argument handling.

``np.cross`` spends ~30 µs a call moving axes and ``np.linalg.norm`` several µs normalising its axis
argument: the analysis takes thousands of them on three points or a few hundred rows at a time. These
compute the same products and sums in the same order, so they give the same bits (the analysis' output
must not change by a last digit).
"""

from __future__ import annotations

import math

import numpy as np


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors: the same products in the same order (so the same bits)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def norm(v: np.ndarray) -> float:
    """``np.linalg.norm`` of a vector: what it computes (``sqrt(v.dot(v))``, so the same bits)."""
    return math.sqrt(float(v.dot(v)))


def mean_rows(rows) -> np.ndarray:
    """``np.mean(rows, axis=0)`` of a few vectors: numpy sums axis 0 a row after the other and divides
    by the count, so this gives the same bits without building the array and the reduction's set-up."""
    acc = rows[0]
    for r in rows[1:]:
        acc = acc + r
    return acc / len(rows)


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two (N, 3) arrays row by row: numpy's ``a1*b2 - a2*b1, ...`` column products."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b, float))
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    np.subtract(a1 * b2, a2 * b1, out=out[:, 0])
    np.subtract(a2 * b0, a0 * b2, out=out[:, 1])
    np.subtract(a0 * b1, a1 * b0, out=out[:, 2])
    return out


def row_norms(x: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(x, axis=1)`` of a real (N, K) array: ``sqrt(add.reduce(x * x, axis=1))``."""
    return np.sqrt(np.add.reduce(x * x, axis=1))
