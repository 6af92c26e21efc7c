"""Energy-based drape: the pin-jointed net whose free nodes minimise the ply's shear energy.

The geodesic drape (core.drape.net) fixes the net by its two generators, laid as geodesics from the
seed; every other node follows from the fabric's kinematics. Real fabric does not choose geodesic
generators: it takes the shape that costs the least shear. As in KinDrape (Krogh et al., Struct.
Multidisc. Optim. 2021, whose Newton-Raphson step picks each generator cell's angle so that its shear
vanishes), but globally over the ply, this module moves every node of the net to minimise

    E = sum over the ply's cells of gamma_c^2   (gamma_c: the cell's shear angle, rad)

subject to every node lying on the tool and every warp and weft segment keeping the net step; the seed
node and its first neighbour along the warp stay where the geodesic drape put them (the seed point and
fibre direction the engineer gave). The solver is Gauss-Newton (Levenberg-damped) on the tangent space
of the constraints, each step followed by a projection back onto them (minimum-norm Newton steps) and
kept only if the energy drops. It starts from the geodesic net, which satisfies the constraints.

The energy weighs each cell by the share of its flat square inside the outline (the integral of the
squared shear over the ply); the cells that only touch it are carried along with a small weight, so
that every point of the outline has its cell and no cell of the net folds freely.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import shapely
from scipy import sparse
from scipy.sparse import linalg as splinalg
from shapely import affinity
from shapely.geometry import Polygon

from ..base.errors import InputError
from ..geometry.surface import TriSurface
from .trim import Net, _to_grid  # the net as a Protocol (core.drape.net.Net imports this module)

#: the weight in the energy of a cell that only touches the outline: it carries no fabric, but a net
#: cell that costs nothing could fold freely (and a point of the outline on its side lies in it)
MIN_WEIGHT = 1e-3
#: the most nodes an energy drape moves (its sparse solves grow faster than the net)
MAX_NODES = 40_000
#: a node counts as on the tool after relaxing when its closest surface point is this near (mm)
ON_SURFACE_MM = 0.05


@dataclass(frozen=True)
class Relaxation:
    """What the energy drape did: shear energy before (the geodesic net) and after, and how well the
    constraints hold at the end."""

    energy_start: float  # sum of the cells' squared shears (rad^2) times their share of the ply
    energy: float
    iterations: int
    cells: int  # cells in the energy (those of the ply and those touching it)
    nodes: int  # nodes moved
    max_length_error_mm: float  # largest |segment length - step|
    max_off_tool_mm: float  # largest distance of a node from the tool

    def to_json(self) -> dict:
        return {
            "energy_start_rad2": self.energy_start,
            "energy_rad2": self.energy,
            "iterations": self.iterations,
            "cells": self.cells,
            "nodes": self.nodes,
            "max_length_error_mm": self.max_length_error_mm,
            "max_off_tool_mm": self.max_off_tool_mm,
        }


def ply_cells(outline: Polygon, net: Net) -> tuple[np.ndarray, np.ndarray]:
    """(ni-1, nj-1) the share of each cell's flat square inside the outline, and the cells touching it."""
    ni, nj = net.xyz.shape[0] - 1, net.xyz.shape[1] - 1
    g = affinity.affine_transform(outline, _to_grid(net))
    i_lo, j_lo, i_hi, j_hi = g.bounds
    ia, ib = max(0, int(np.floor(i_lo)) - 1), min(ni, int(np.ceil(i_hi)) + 1)
    ja, jb = max(0, int(np.floor(j_lo)) - 1), min(nj, int(np.ceil(j_hi)) + 1)
    overlap = np.zeros((ni, nj))
    touch = np.zeros((ni, nj), bool)
    if ia >= ib or ja >= jb:
        return overlap, touch
    ci, cj = np.meshgrid(np.arange(ia, ib), np.arange(ja, jb), indexing="ij")
    boxes = shapely.box(ci.ravel(), cj.ravel(), ci.ravel() + 1, cj.ravel() + 1)
    shapely.prepare(g)
    hit = shapely.intersects(g, boxes)
    area = np.zeros(len(boxes))
    area[hit] = shapely.area(shapely.intersection(boxes[hit], g))
    touch[ia:ib, ja:jb] = hit.reshape(ci.shape)
    overlap[ia:ib, ja:jb] = np.clip(area, 0.0, 1.0).reshape(ci.shape)
    return overlap, touch


@dataclass(frozen=True)
class _Problem:
    """The net's active nodes, segments and energy cells as index arrays into one (N, 3) array."""

    ij: np.ndarray  # (N, 2) net indices of the active nodes
    var: np.ndarray  # (N,) column block of each node, -1 for a fixed one
    edges: np.ndarray  # (M, 2) node pairs one step apart
    cells: np.ndarray  # (C, 4) corners 00, 10, 01, 11 of the energy cells
    weight: np.ndarray  # (C,) each cell's share of the ply (a floor of MIN_WEIGHT for a touching cell)
    step: float

    @property
    def n_var(self) -> int:
        return 3 * int((self.var >= 0).sum())


def _problem(net: Net, overlap: np.ndarray, touch: np.ndarray, fixed: list[tuple[int, int]]) -> _Problem:
    ni, nj = net.xyz.shape[:2]
    active = np.zeros((ni, nj), bool)
    for di in (0, 1):
        for dj in (0, 1):
            active[di : ni - 1 + di, dj : nj - 1 + dj] |= touch
    index = np.full((ni, nj), -1)
    ij = np.argwhere(active)
    index[ij[:, 0], ij[:, 1]] = np.arange(len(ij))
    var = np.arange(len(ij))
    for f in fixed:
        var[index[f]] = -1
    free = var >= 0
    var[free] = np.arange(int(free.sum()))
    # a segment is in the net when a touching cell has it as a side
    seg_i = np.zeros((ni - 1, nj), bool)  # (i, j)-(i+1, j)
    seg_i[:, :-1] |= touch
    seg_i[:, 1:] |= touch
    seg_j = np.zeros((ni, nj - 1), bool)  # (i, j)-(i, j+1)
    seg_j[:-1, :] |= touch
    seg_j[1:, :] |= touch
    a = np.argwhere(seg_i)
    b = np.argwhere(seg_j)
    edges = np.vstack(
        [
            np.column_stack([index[a[:, 0], a[:, 1]], index[a[:, 0] + 1, a[:, 1]]]),
            np.column_stack([index[b[:, 0], b[:, 1]], index[b[:, 0], b[:, 1] + 1]]),
        ]
    )
    edges = edges[(var[edges[:, 0]] >= 0) | (var[edges[:, 1]] >= 0)]  # not the fixed seed segment
    c = np.argwhere(touch)
    cells = np.column_stack(
        [
            index[c[:, 0], c[:, 1]],
            index[c[:, 0] + 1, c[:, 1]],
            index[c[:, 0], c[:, 1] + 1],
            index[c[:, 0] + 1, c[:, 1] + 1],
        ]
    )
    weight = np.maximum(overlap[c[:, 0], c[:, 1]], MIN_WEIGHT)
    return _Problem(ij, var, edges, cells, weight, float(net.step))


def _shear(p: _Problem, x: np.ndarray, jacobian: bool = False):
    """Cell shear angles (rad: 90 degrees minus the angle between the cell's mean warp and weft edges,
    as Net.cell_shear_deg), each times the root of its weight, and with ``jacobian`` their derivative by
    the free coordinates: E = sum of their squares = sum of w_c gamma_c^2."""
    x00, x10, x01, x11 = (x[p.cells[:, k]] for k in range(4))
    e1 = x10 - x00 + x11 - x01
    e2 = x01 - x00 + x11 - x10
    n1, n2 = np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1)
    c = np.clip(np.einsum("ij,ij->i", e1, e2) / (n1 * n2), -1 + 1e-12, 1 - 1e-12)
    sw = np.sqrt(p.weight)
    r = sw * np.arcsin(c)
    if not jacobian:
        return r
    k = sw / np.sqrt(1 - c * c)
    g1 = k[:, None] * (e2 / (n1 * n2)[:, None] - (c / n1**2)[:, None] * e1)
    g2 = k[:, None] * (e1 / (n1 * n2)[:, None] - (c / n2**2)[:, None] * e2)
    grads = (-g1 - g2, g1 - g2, -g1 + g2, g1 + g2)  # by x00, x10, x01, x11
    rows, cols, vals = [], [], []
    cell = np.arange(len(p.cells))
    for k4, gk in enumerate(grads):
        v = p.var[p.cells[:, k4]]
        ok = v >= 0
        for d in range(3):
            rows.append(cell[ok])
            cols.append(3 * v[ok] + d)
            vals.append(gk[ok, d])
    jac = sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(len(cell), p.n_var)
    )
    return r, jac


def _constraints(p: _Problem, surface: TriSurface, x: np.ndarray):
    """Residuals (mm) of the segment lengths ((|d|^2 - s^2) / 2s) and of the free nodes' heights over
    the tool, and their Jacobian by the free coordinates."""
    s = p.step
    a, b = p.edges[:, 0], p.edges[:, 1]
    d = x[a] - x[b]
    c_len = (np.einsum("ij,ij->i", d, d) - s * s) / (2 * s)
    free = np.flatnonzero(p.var >= 0)
    _q, face, height = surface.project(x[free])
    nrm = surface.normals[face]
    rows, cols, vals = [], [], []
    e = np.arange(len(a))
    for node, sign in ((a, 1.0), (b, -1.0)):
        v = p.var[node]
        ok = v >= 0
        for k in range(3):
            rows.append(e[ok])
            cols.append(3 * v[ok] + k)
            vals.append(sign * d[ok, k] / s)
    m = len(a)
    for k in range(3):
        rows.append(m + np.arange(len(free)))
        cols.append(3 * p.var[free] + k)
        vals.append(nrm[:, k])
    jac = sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(m + len(free), p.n_var),
    )
    return np.concatenate([c_len, height]), jac


def _add(p: _Problem, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    out = x.copy()
    free = p.var >= 0
    out[free] += dx.reshape(-1, 3)[p.var[free]]
    return out


def _project(p: _Problem, surface: TriSurface, x: np.ndarray, tol: float) -> tuple[np.ndarray, bool]:
    """Back onto the constraints by minimum-norm Newton steps x - A^T (A A^T)^-1 c, with A A^T factored
    once at the first point (a chord method: A barely changes over a projection)."""
    c, a = _constraints(p, surface, x)
    lu = None
    for _ in range(30):
        if np.abs(c).max(initial=0.0) < tol:
            return x, True
        if lu is None:
            aat = (a @ a.T).tocsc() + 1e-12 * sparse.identity(a.shape[0], format="csc")
            lu = splinalg.splu(aat)
        x = _add(p, x, -(a.T @ lu.solve(c)))
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e12:
            return x, False
        c, _a = _constraints(p, surface, x)
    return x, False


def _tangent_step(r: np.ndarray, jac, a, mu: float) -> np.ndarray:
    """argmin |r + J dx|^2 + mu |dx|^2 subject to A dx = 0 (the KKT system, sparse LU)."""
    n, m = jac.shape[1], a.shape[0]
    h = (jac.T @ jac).tocsc() + mu * sparse.identity(n, format="csc")
    kkt = sparse.bmat([[h, a.T], [a, None]], format="csc")
    rhs = np.concatenate([-(jac.T @ r), np.zeros(m)])
    return splinalg.spsolve(kkt, rhs)[:n]


def relax(
    surface: TriSurface,
    net: Net,
    outline: Polygon,
    where: str,
    max_iter: int = 60,
    rtol: float = 1e-6,
) -> tuple[Net, Relaxation]:
    """The energy drape of ``outline`` started from the geodesic ``net`` (nodes outside the ply's cells
    become NaN). Raises InputError when the ply's cells leave the tool in the start net or after."""
    overlap, touch = ply_cells(outline, net)
    if not (overlap > 0).any():
        raise InputError(f"{where}: the outline covers no cell of the net")
    seed = (net.i0, net.j0)
    ni, nj = net.xyz.shape[:2]
    corner = np.zeros((ni, nj), bool)
    for di in (0, 1):
        for dj in (0, 1):
            corner[di : ni - 1 + di, dj : nj - 1 + dj] |= touch
    if not corner[seed]:
        raise InputError(f"{where}: the energy drape needs the seed inside the ply's outline")
    near = [(net.i0 + 1, net.j0), (net.i0 - 1, net.j0), (net.i0, net.j0 + 1), (net.i0, net.j0 - 1)]
    near = [q for q in near if 0 <= q[0] < ni and 0 <= q[1] < nj and corner[q]]
    if not near:
        raise InputError(f"{where}: the ply is too small for the energy drape at this step")
    x_net = net.xyz
    if not np.all(np.isfinite(x_net[corner])):
        k = np.argwhere(corner & ~np.all(np.isfinite(x_net), axis=2))[0]
        u, v = net.uv_of(k[None].astype(float))[0]
        raise InputError(
            f"{where}: the ply does not fit on the tool: the net leaves the tool surface (or locks) "
            f"near flat point ({u:.0f}, {v:.0f}) mm before the energy drape can start; is the outline "
            "larger than the tool, or the seed too near its edge?"
        )
    p = _problem(net, overlap, touch, [seed, near[0]])
    if len(p.ij) > MAX_NODES:
        raise InputError(
            f"{where}: the energy drape moves {len(p.ij)} nodes, more than {MAX_NODES}; use a larger step"
        )
    x = x_net[p.ij[:, 0], p.ij[:, 1]].copy()
    tol = 1e-7 * p.step
    r = _shear(p, x)
    e0 = e = float(r @ r)
    it = 0
    mu = 1e-4 / p.step**2
    while it < max_iter and e > 1e-24 and mu < 1e6 / p.step**2:
        it += 1
        r, jac = _shear(p, x, jacobian=True)
        _c, a = _constraints(p, surface, x)
        dx = _tangent_step(r, jac, a, mu)
        if not np.all(np.isfinite(dx)):
            mu *= 100.0
            continue
        taken = False
        for alpha in (1.0, 0.5, 0.25, 0.125):
            xt, ok = _project(p, surface, _add(p, x, alpha * dx), tol)
            if ok:
                rt = _shear(p, xt)
                et = float(rt @ rt)
                if et < e:
                    taken = True
                    break
        if not taken:
            mu *= 100.0
            continue
        drop = e - et
        x, e = xt, et
        mu = max(mu / 10.0 if alpha == 1.0 else mu * 10.0, 1e-9 / p.step**2)
        if drop <= rtol * e:
            break
    q, _f, _h = surface.project(x)
    off = np.linalg.norm(x - q, axis=1)
    if off.max() > ON_SURFACE_MM:
        k = p.ij[int(np.argmax(off))]
        u, v = net.uv_of(k[None].astype(float))[0]
        raise InputError(
            f"{where}: the energy drape pulls the net {off.max():.1f} mm off the tool near flat point "
            f"({u:.0f}, {v:.0f}) mm (past its edge); use the geodesic drape with 'trim', or move the seed"
        )
    lengths = np.linalg.norm(x[p.edges[:, 0]] - x[p.edges[:, 1]], axis=1)
    xyz = np.full_like(x_net, np.nan)
    xyz[p.ij[:, 0], p.ij[:, 1]] = x
    info = Relaxation(
        e0,
        e,
        it,
        len(p.cells),
        int((p.var >= 0).sum()),
        float(np.abs(lengths - p.step).max(initial=0.0)),
        float(off.max(initial=0.0)),
    )
    return replace(net, xyz=xyz, on=None), info
