"""A mesh's open rim and its vertex adjacency, against brute force over the faces' edges.

The analysis builds both for every ply and tool; their fast forms (integer edge keys, scipy's
duplicate-summing CSR conversion) must give exactly what a count of each edge gives by hand: the rim
edges used by one face, in (low, high) vertex order, and the 0/1 matrix "same vertex or joined by an
edge" in canonical CSR (sorted indices, one entry each).
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from plyteam.core.drape.fit import rim_edges
from plyteam.core.geometry.measures import _ring_matrix


def _grid(nx: int, ny: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """nx x ny quads split into triangles, vertices jittered, faces shuffled (no order to lean on)."""
    rng = np.random.default_rng(seed)
    v = np.array([(i, j, 0.0) for j in range(ny + 1) for i in range(nx + 1)], float)
    v[:, :2] += rng.uniform(-0.2, 0.2, (len(v), 2))
    f = []
    for j in range(ny):
        for i in range(nx):
            a, b = j * (nx + 1) + i, (j + 1) * (nx + 1) + i
            f += [(a, a + 1, b + 1), (a, b + 1, b)]
    f = np.array(f)[rng.permutation(2 * nx * ny)]
    return v, f


def _edges(f: np.ndarray) -> list[tuple[int, int]]:
    return [tuple(sorted((int(t[k]), int(t[(k + 1) % 3])))) for t in f for k in range(3)]


@pytest.mark.parametrize(("nx", "ny"), [(1, 1), (3, 2), (17, 9)])
def test_rim_edges_are_the_edges_of_one_face(nx, ny):
    v, f = _grid(nx, ny, nx)
    once = sorted(e for e, c in Counter(_edges(f)).items() if c == 1)
    assert len(once) == 2 * (nx + ny)  # the grid's perimeter, by hand
    want = v[np.array(once)].reshape(-1, 2, 3)
    got = rim_edges(v, f)
    assert got.shape == want.shape and np.array_equal(got, want)


def test_rim_edges_of_a_closed_mesh_and_of_none():
    tet = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]])
    assert rim_edges(np.eye(4, 3), tet).shape == (0, 2, 3)
    assert rim_edges(np.zeros((0, 3)), np.zeros((0, 3), int)).shape == (0, 2, 3)


@pytest.mark.parametrize(("nx", "ny"), [(1, 1), (4, 3), (20, 11)])
def test_ring_matrix_is_adjacency_plus_identity(nx, ny):
    v, f = _grid(nx, ny, ny)
    nv = len(v)
    dense = np.eye(nv)
    for a, b in _edges(f):
        dense[a, b] = dense[b, a] = 1.0
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    m = _ring_matrix(edges, nv)
    assert m.has_canonical_format and m.has_sorted_indices
    assert np.array_equal(m.toarray(), dense)
    assert np.all(m.data == 1.0) and m.nnz == int(dense.sum())
