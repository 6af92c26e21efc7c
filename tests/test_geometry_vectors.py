"""The analysis' cross products and norms give numpy's own bits (the analysis output must not change by a
last digit when they replace ``np.cross`` / ``np.linalg.norm``): checked against numpy itself on random
vectors over many magnitudes, and on hand-worked ones."""

from __future__ import annotations

import numpy as np
import pytest
from plyteam.core.geometry.vectors import cross3, cross_rows, mean_rows, norm, row_norms


def _pairs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-6, 6, size=(n, 1))
    b = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-6, 6, size=(n, 1))
    return a, b


@pytest.mark.parametrize("n", [1, 2, 3, 17, 1000, 20_000])
def test_rows_are_numpys_bits(n):
    a, b = _pairs(n, n)
    assert np.array_equal(cross_rows(a, b), np.cross(a, b))
    assert np.array_equal(row_norms(a), np.linalg.norm(a, axis=1))
    assert np.array_equal(row_norms(cross_rows(a, b)), np.linalg.norm(np.cross(a, b), axis=1))


def test_vectors_are_numpys_bits():
    a, b = _pairs(500, 7)
    for u, w in zip(a, b, strict=True):
        assert np.array_equal(cross3(u, w), np.cross(u, w))
        assert norm(u) == np.linalg.norm(u)
        assert norm(u - w) == np.linalg.norm(u - w)


def test_means_are_numpys_bits():
    a, b = _pairs(500, 11)
    for k in (1, 2, 3, 4):
        for i in range(0, len(a) - k, k):
            rows = [a[i + j] * b[i + j] for j in range(k)]
            assert np.array_equal(mean_rows(rows), np.mean(rows, axis=0))
            assert np.array_equal(mean_rows(rows), np.array(rows).mean(axis=0))


def test_by_hand():
    x, y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    assert cross3(x, y).tolist() == [0.0, 0.0, 1.0]
    assert cross3(y, x).tolist() == [0.0, 0.0, -1.0]
    assert cross_rows(np.array([[2.0, 3.0, 4.0]]), np.array([[5.0, 6.0, 7.0]])).tolist() == [
        [-3.0, 6.0, -3.0]
    ]
    assert norm(np.array([3.0, 4.0, 12.0])) == 13.0
    assert row_norms(np.array([[3.0, 4.0, 0.0], [0.0, 5.0, 12.0]])).tolist() == [5.0, 13.0]
