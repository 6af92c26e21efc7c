"""Kinematic draping: the pin-jointed net (fishnet) of a woven ply laid on the tool surface.

A composites engineer has the tool surface, a seed point, a fibre direction and the ply's flat
outline; the draped shape follows from the fabric's kinematics. The fabric is a net of inextensible
warp and weft segments of length ``step`` pinned at their crossings, free to shear:
1. two generators start at the seed, along the fibre direction and across it, as straight as the
   surface lets them (each node the point at distance ``step`` from the last, on the surface, in the
   plane of the last segment and the surface normal, i.e. a discrete geodesic);
2. every other node closes a cell: it is the point on the surface at distance ``step`` from both its
   warp and its weft neighbour (on the side away from the cell's third node), computed front by front
   (all nodes with the same |i| + |j| at once);
3. the shear angle of a cell is 90 degrees minus the angle between its warp and weft edges.
The ply's mesh is its flat outline triangulated (UV = flat pattern, mm) and carried onto the net by
bilinear interpolation in the cell, then onto the surface.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import Polygon

from ..base.errors import InputError
from ..geometry import meshing
from ..geometry.surface import TriSurface
from .energy import Relaxation, relax
from .steering import warp_along_curve
from .trim import Trim, bilinear, trim_to_tool

#: a node counts as on the tool when its closest surface point is this near (mm)
ON_SURFACE_MM = 0.05
#: locking angles (deg) per material class: conservative picture-frame values (docs/plybook.md)
LOCKING_ANGLE_DEG = {"woven": 40.0, "satin": 45.0, "ncf": 30.0, "ud": 5.0}
#: how the net is laid: geodesic generators (kinematic) or the least shear energy (core.drape.energy)
METHODS = ("geodesic", "energy")


@dataclass(frozen=True, eq=False)
class Net:
    """Nodes ``xyz[i, j]`` at flat ``origin_uv + R(angle)·(i·step, j·step)``; NaN where off the tool."""

    xyz: np.ndarray  # (ni, nj, 3)
    i0: int  # index of the seed row/column in the arrays
    j0: int
    step: float
    origin_uv: np.ndarray
    warp_uv: np.ndarray  # unit direction of the warp (i) in the flat pattern
    #: (ni, nj) nodes on the tool; in a net built with ``virtual=True`` the others that are finite are
    #: virtual: the net carried on past the tool's edge (or over a hole) in the plane of the last cells
    on: np.ndarray | None = None

    @property
    def weft_uv(self) -> np.ndarray:
        return np.array([-self.warp_uv[1], self.warp_uv[0]])

    @property
    def on_tool(self) -> np.ndarray:
        """(ni, nj) nodes that lie on the tool surface."""
        return np.all(np.isfinite(self.xyz), axis=2) if self.on is None else self.on

    def node_shear_deg(self) -> np.ndarray:
        """(ni, nj) shear angle at each node: 90 degrees minus the angle between the warp and weft through
        it (central differences, one-sided at the net's edge; NaN where neither side is known)."""
        warp = _tangent(self.xyz, axis=0)
        weft = _tangent(self.xyz, axis=1)
        cos = np.einsum("ijk,ijk->ij", warp, weft) / (
            np.linalg.norm(warp, axis=2) * np.linalg.norm(weft, axis=2)
        )
        return 90.0 - np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))

    def uv_of(self, g: np.ndarray) -> np.ndarray:
        """Flat pattern points (mm) of net coordinates ``g`` (fractional i, j from the array origin)."""
        g = np.atleast_2d(g)
        return self.origin_uv + self.step * (
            (g[:, :1] - self.i0) * self.warp_uv + (g[:, 1:] - self.j0) * self.weft_uv
        )

    def cell_shear_deg(self) -> np.ndarray:
        """(ni-1, nj-1) shear angles of the cells (NaN where a corner is off the tool)."""
        a = self.xyz[1:, :-1] - self.xyz[:-1, :-1]
        b = self.xyz[:-1, 1:] - self.xyz[:-1, :-1]
        c = self.xyz[1:, 1:] - self.xyz[:-1, 1:]  # opposite sides, averaged for a centred estimate
        d = self.xyz[1:, 1:] - self.xyz[1:, :-1]
        e1, e2 = a + c, b + d
        cos = np.einsum("ijk,ijk->ij", e1, e2) / (np.linalg.norm(e1, axis=2) * np.linalg.norm(e2, axis=2))
        return 90.0 - np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))

    def grid_uv(self, uv: np.ndarray) -> np.ndarray:
        """Flat pattern points in net coordinates (fractional i, j from the array origin)."""
        d = np.asarray(uv, float) - self.origin_uv
        return np.column_stack(
            [d @ self.warp_uv / self.step + self.i0, d @ self.weft_uv / self.step + self.j0]
        )


def _tangent(x: np.ndarray, axis: int) -> np.ndarray:
    """Fibre direction through each node along ``axis``: central difference, one-sided at an end."""
    nan = np.full_like(np.take(x, [0], axis=axis), np.nan)
    fwd = np.concatenate([np.diff(x, axis=axis), nan], axis=axis)
    bwd = np.concatenate([nan, np.diff(x, axis=axis)], axis=axis)
    both = fwd + bwd
    return np.where(np.isfinite(both), both, np.where(np.isfinite(fwd), fwd, bwd))


@dataclass(frozen=True, eq=False)
class Drape:
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    shear_deg: np.ndarray  # per face
    net: Net
    max_shear_deg: float
    max_height_mm: float  # largest distance of a net node from the surface
    flat: Polygon | None = None  # the flat pattern the drape implies (the trimmed outline when trimmed)
    trim: Trim | None = None  # what was cut at the tool's edge (a drape with ``trim=True``)
    relaxation: Relaxation | None = None  # the energy drape's record (``method="energy"``)

    def node_locked(self, locking_deg: float) -> np.ndarray:
        """(ni, nj) nodes sheared beyond the material's locking angle (the fabric wrinkles there)."""
        s = self.net.node_shear_deg()
        return np.isfinite(s) & (np.abs(s) > locking_deg)


def _on_plane(
    base: np.ndarray, a_vec: np.ndarray, b_vec: np.ndarray, q: np.ndarray, n: np.ndarray, theta: np.ndarray
) -> np.ndarray:
    """Angle of ``base + cos·a_vec + sin·b_vec`` on the plane through ``q`` with normal ``n``, nearest ``theta``."""
    c = np.einsum("ij,ij->i", base - q, n)
    a, b = np.einsum("ij,ij->i", a_vec, n), np.einsum("ij,ij->i", b_vec, n)
    amp = np.maximum(np.hypot(a, b), 1e-12)
    phi = np.arctan2(b, a)
    delta = np.arccos(np.clip(-c / amp, -1.0, 1.0))
    roots = np.stack([phi + delta, phi - delta])
    d = (roots - theta + np.pi) % (2 * np.pi) - np.pi
    k = np.argmin(np.abs(d), axis=0)
    return theta + d[k, np.arange(len(theta))]


def _solve_on_surface(
    surface: TriSurface, base: np.ndarray, a_vec: np.ndarray, b_vec: np.ndarray, iters: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """Points ``base + cos(t)·a_vec + sin(t)·b_vec`` on the surface, ``t`` near 0.

    Each iteration intersects the circle with the plane of the face under the current point, exactly;
    it settles once the face no longer changes (two or three iterations on a smooth tool).
    """
    theta = np.zeros(len(base))
    x = base + a_vec
    for _ in range(iters):
        q, face, ht = surface.project(x)
        if np.all(np.abs(ht) < 1e-6):
            break
        theta = _on_plane(base, a_vec, b_vec, q, surface.normals[face], theta)
        x = base + np.cos(theta)[:, None] * a_vec + np.sin(theta)[:, None] * b_vec
    else:
        q, _f, _h = surface.project(x)
    return x, np.linalg.norm(x - q, axis=1) < ON_SURFACE_MM


def _circle_point(
    surface: TriSurface,
    a: np.ndarray,
    b: np.ndarray,
    away: np.ndarray,
    h: float,
    virtual: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Points on the surface at distance ``h`` from both ``a`` and ``b`` (away from ``away``).

    Returns the points and which are valid (solvable and on the tool). ``virtual``: also the points
    off the tool, each on the plane of the face nearest (past the edge) or, out of the surface's reach,
    the rhombus completion in the plane of its three neighbours; valid then means solvable only.
    """
    m = (a + b) / 2
    w = b - a
    c = np.linalg.norm(w, axis=1)
    ok = c < 2 * h * 0.999
    w = w / np.maximum(c, 1e-12)[:, None]
    r = np.sqrt(np.maximum(h * h - c * c / 4, 0.0))
    n = np.cross(a - away, b - away)  # normal of the cell (either sign: only spans the circle plane)
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-12)[:, None]
    u2 = n - np.einsum("ij,ij->i", n, w)[:, None] * w
    u2 /= np.maximum(np.linalg.norm(u2, axis=1), 1e-12)[:, None]
    u1 = np.cross(w, u2)
    u1 *= np.sign(np.einsum("ij,ij->i", u1, m - away) + 1e-12)[:, None]
    if not virtual:
        x, on = _solve_on_surface(surface, m, r[:, None] * u1, r[:, None] * u2)
        return x, ok & on
    x = m + r[:, None] * u1
    near = ~_out_of_reach(surface, m, h)
    if near.any():
        x[near], _on = _solve_on_surface(surface, m[near], r[near, None] * u1[near], r[near, None] * u2[near])
    return x, ok


def _out_of_reach(surface: TriSurface, centre: np.ndarray, h: float) -> np.ndarray:
    """Points whose sphere of radius ``h`` cannot touch the surface (a lower bound from the nearest
    face centroid): their net nodes are virtual without a closest-point search, which far off the
    tool would look at many faces."""
    d, _k = surface.tree.query(centre, k=1)
    return np.asarray(d).reshape(len(centre)) - surface.radius > h + 2 * ON_SURFACE_MM


def _geodesic_steps(
    surface: TriSurface,
    start: np.ndarray,
    dirs: np.ndarray,
    h: float,
    n: int,
    virtual: bool = False,
) -> np.ndarray:
    """``n`` nodes along each direction from ``start`` (rows of ``dirs``), each ``h`` from the last,
    in the plane of the last segment and the surface normal (a discrete geodesic). ``virtual``: past
    the tool's edge they go on straight in the plane of the last face (and come back onto the tool
    beyond a hole) instead of stopping."""
    if virtual:
        return _virtual_geodesic_steps(surface, start, dirs, h, n)
    k = len(dirs)
    out = np.full((k, n + 1, 3), np.nan)
    out[:, 0] = start
    prev = np.repeat(start[None], k, axis=0)
    t = dirs.copy()
    alive = np.ones(k, bool)
    _q, face, _ht = surface.project(prev)
    nrm = surface.normals[face]
    for s in range(1, n + 1):
        t = t - np.einsum("ij,ij->i", t, nrm)[:, None] * nrm
        t /= np.maximum(np.linalg.norm(t, axis=1), 1e-12)[:, None]
        x, on = _solve_on_surface(surface, prev, h * t, h * nrm)
        alive &= on
        out[alive, s] = x[alive]
        _q, face, _ht = surface.project(x)
        nrm = surface.normals[face]
        t = (x - prev) / h
        prev = x
    return out


def _virtual_geodesic_steps(
    surface: TriSurface, start: np.ndarray, dirs: np.ndarray, h: float, n: int
) -> np.ndarray:
    k = len(dirs)
    out = np.full((k, n + 1, 3), np.nan)
    out[:, 0] = start
    prev = np.repeat(start[None], k, axis=0)
    t = dirs.copy()
    _q, face, _ht = surface.project(prev)
    nrm = surface.normals[face]
    for s in range(1, n + 1):
        t = t - np.einsum("ij,ij->i", t, nrm)[:, None] * nrm
        t /= np.maximum(np.linalg.norm(t, axis=1), 1e-12)[:, None]
        x = prev + h * t
        near = ~_out_of_reach(surface, prev, h)
        if near.any():
            x[near], _on = _solve_on_surface(surface, prev[near], h * t[near], h * nrm[near])
            _q, face, _ht = surface.project(x[near])
            nrm[near] = surface.normals[face]
        out[:, s] = x
        t = (x - prev) / h
        prev = x
    return out


def build_net(
    surface: TriSurface,
    seed: np.ndarray,
    direction: np.ndarray,
    step: float,
    i_range: tuple[int, int],
    j_range: tuple[int, int],
    origin_uv: np.ndarray,
    warp_uv: np.ndarray,
    virtual: bool = False,
    seed_curve: np.ndarray | None = None,
    where: str = "drape",
) -> Net:
    """The fishnet over node indices ``i_range`` x ``j_range`` (inclusive, the seed at 0, 0).

    ``virtual``: the net goes on past the tool's edge and over holes in it (nodes off the tool kept,
    flagged in ``Net.on``), so that it can be trimmed at the boundary and reaches the tool beyond a hole.
    ``seed_curve``: a polyline on the tool through the seed that the warp generator follows (steering).
    """
    q, face, _ht = surface.project(seed[None])
    seed = q[0]
    n = surface.normals[face[0]]
    d = np.asarray(direction, float)
    d = d - (d @ n) * n
    if np.linalg.norm(d) < 1e-9:
        raise InputError("drape: the fibre direction is normal to the tool at the seed point")
    d /= np.linalg.norm(d)
    e = np.cross(n, d)  # weft: +90 degrees from the warp seen from outside
    (ia, ib), (ja, jb) = i_range, j_range
    ni, nj = ib - ia + 1, jb - ja + 1
    i0, j0 = -ia, -ja
    xyz = np.full((ni, nj, 3), np.nan)
    lens = [ib, -ia, jb, -ja]
    n_gen = max(max(lens), 1)
    if seed_curve is not None:
        fwd, bwd, d = warp_along_curve(surface, seed_curve, seed, d, step, n_gen, where)
        d = d - (d @ n) * n
        d /= np.linalg.norm(d)
        e = np.cross(n, d)
    gens = _geodesic_steps(surface, seed, np.array([d, -d, e, -e]), step, n_gen, virtual)
    if seed_curve is not None:  # the warp arms along the curve, geodesic on past its ends
        for g, arm in ((0, fwd), (1, bwd)):
            m = int(np.all(np.isfinite(arm), axis=1).sum())  # nodes on the curve, the seed included
            gens[g, :m] = arm[:m]
            if m <= n_gen and m >= 2:
                rest = _geodesic_steps(
                    surface,
                    arm[m - 1],
                    ((arm[m - 1] - arm[m - 2]) / step)[None],
                    step,
                    n_gen + 1 - m,
                    virtual,
                )
                gens[g, m - 1 :] = rest[0]
    xyz[i0:, j0] = gens[0, : ib + 1]
    xyz[i0::-1, j0] = gens[1, : -ia + 1]
    xyz[i0, j0:] = gens[2, : jb + 1]
    xyz[i0, j0::-1] = gens[3, : -ja + 1]
    ii, jj = np.meshgrid(np.arange(ni) - i0, np.arange(nj) - j0, indexing="ij")
    front = np.abs(ii) + np.abs(jj)
    for k in range(2, int(front.max()) + 1):
        sel = (front == k) & (ii != 0) & (jj != 0)
        if not sel.any():
            continue
        a_i, a_j = np.nonzero(sel)
        si, sj = np.sign(ii[sel]), np.sign(jj[sel])
        pa = xyz[a_i - si, a_j]  # warp neighbour (one step back along i)
        pb = xyz[a_i, a_j - sj]
        pc = xyz[a_i - si, a_j - sj]
        known = (
            np.all(np.isfinite(pa), axis=1)
            & np.all(np.isfinite(pb), axis=1)
            & np.all(np.isfinite(pc), axis=1)
        )
        if not known.any():
            continue
        x, ok = _circle_point(surface, pa[known], pb[known], pc[known], step, virtual)
        idx = np.flatnonzero(known)[ok]
        xyz[a_i[idx], a_j[idx]] = x[ok]
    on = None
    if virtual:
        on = np.all(np.isfinite(xyz), axis=2)
        ii, jj = np.nonzero(on)
        far = _out_of_reach(surface, xyz[ii, jj], 0.0)
        on[ii[far], jj[far]] = False
        ii, jj = ii[~far], jj[~far]
        q, _f, _h = surface.project(xyz[ii, jj])
        on[ii, jj] = np.linalg.norm(xyz[ii, jj] - q, axis=1) < ON_SURFACE_MM
    return Net(xyz, i0, j0, float(step), np.asarray(origin_uv, float), np.asarray(warp_uv, float), on)


def _seed_on_tool(surface: TriSurface, seed: np.ndarray, step: float, where: str) -> np.ndarray:
    if not step > 0:
        raise InputError(f"{where}: 'step_mm' must be a positive number")
    seed = np.asarray(seed, float)
    q, _face, _ht = surface.project(seed[None])
    if np.linalg.norm(q[0] - seed) > max(1.0, 0.05 * step):
        raise InputError(
            f"{where}: seed point ({seed[0]:.1f}, {seed[1]:.1f}, {seed[2]:.1f}) mm is "
            f"{np.linalg.norm(q[0] - seed):.1f} mm off the tool surface"
        )
    return seed


def _check_size(i_range: tuple[int, int], j_range: tuple[int, int], step: float, where: str) -> None:
    if (i_range[1] - i_range[0] + 1) * (j_range[1] - j_range[0] + 1) > 4_000_000:
        raise InputError(
            f"{where}: {step:g} mm step makes a net of more than 4 million nodes; use a larger step"
        )


def drape_outline(
    surface: TriSurface,
    outline: Polygon,
    seed: np.ndarray,
    direction: np.ndarray,
    step: float,
    seed_uv: np.ndarray | None = None,
    warp_angle_deg: float = 0.0,
    target_vertices: int = 1500,
    where: str = "drape",
    trim: bool = False,
    seed_curve: np.ndarray | None = None,
    method: str = "geodesic",
) -> Drape:
    """Drape the flat ``outline`` (mm) from ``seed`` (its point ``seed_uv``, default the centroid) with
    the warp along ``direction`` on the tool and at ``warp_angle_deg`` from +u in the flat pattern.

    ``trim``: the part of the outline that leaves the tool (past its edge, over a hole) is cut away at
    the tool's boundary and reported in ``Drape.trim``; the mesh and ``Drape.flat`` are the trimmed
    ply. The seed may then lie anywhere on the tool, its boundary (a corner) included. Without it such
    an outline is refused, as a ply that does not fit. ``seed_curve``: a polyline on the tool through
    the seed (world mm) that the warp fibres follow from the seed (steering), oriented by ``direction``.
    ``method``: ``geodesic`` (generators laid as geodesics) or ``energy`` (the net of least shear energy
    over the ply's cells, core.drape.energy, started from the geodesic one)."""
    seed = _seed_on_tool(surface, seed, step, where)
    if method not in METHODS:
        raise InputError(f"{where}: drape method must be one of {', '.join(METHODS)}, not {method!r}")
    if method == "energy" and (trim or seed_curve is not None):
        raise InputError(
            f"{where}: the energy drape chooses the fibre paths itself; it takes neither 'trim' nor a "
            "seed curve (use the geodesic drape for those)"
        )
    if seed_uv is None:
        seed_uv = (
            np.asarray(outline.representative_point().coords[0])
            if not outline.contains(outline.centroid)
            else np.asarray(outline.centroid.coords[0])
        )
    a = np.radians(warp_angle_deg)
    warp_uv = np.array([np.cos(a), np.sin(a)])
    corners = np.asarray(outline.exterior.coords)
    rel = corners - seed_uv
    iu, jv = rel @ warp_uv / step, rel @ np.array([-warp_uv[1], warp_uv[0]]) / step
    i_range = (int(np.floor(iu.min())) - 1, int(np.ceil(iu.max())) + 1)
    j_range = (int(np.floor(jv.min())) - 1, int(np.ceil(jv.max())) + 1)
    _check_size(i_range, j_range, step, where)
    net = build_net(
        surface,
        seed,
        direction,
        step,
        i_range,
        j_range,
        np.asarray(seed_uv, float),
        warp_uv,
        virtual=trim,
        seed_curve=seed_curve,
        where=where,
    )
    if method == "energy":
        relaxed, info = relax(surface, net, outline, where)
        return replace(_mesh_on_net(surface, outline, relaxed, target_vertices, where), relaxation=info)
    if not trim:
        return _mesh_on_net(surface, outline, net, target_vertices, where)
    trimmed, report = trim_to_tool(surface, outline, net, where)
    return _mesh_on_net(surface, trimmed, net, target_vertices, where, report)


def drape_boundary(
    surface: TriSurface,
    boundary: np.ndarray,
    seed: np.ndarray,
    direction: np.ndarray,
    step: float,
    seed_uv: np.ndarray | None = None,
    warp_angle_deg: float = 0.0,
    target_vertices: int = 1500,
    where: str = "drape",
    method: str = "geodesic",
) -> Drape:
    """Drape a ply given by its boundary curve on the tool (closed polyline, world mm): the net is laid
    over the region it encloses and the curve is carried back into the net, which gives the flat
    pattern (the seed at ``seed_uv``, default (0, 0)). ``method="energy"``: the least-energy net of the
    region the geodesic net finds (core.drape.energy), the curve then carried back into that net."""
    seed = _seed_on_tool(surface, seed, step, where)
    if method not in METHODS:
        raise InputError(f"{where}: drape method must be one of {', '.join(METHODS)}, not {method!r}")
    pts = np.asarray(boundary, float)
    seg = np.roll(pts, -1, axis=0) - pts
    n = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / (step / 2)).astype(int))
    dense = np.vstack([pts[k] + np.arange(n[k])[:, None] / n[k] * seg[k] for k in range(len(pts))])
    on, _f, _h = surface.project(dense)
    off = np.linalg.norm(on - dense, axis=1)
    given = np.concatenate([[0], np.cumsum(n)[:-1]])
    if off[given].max() > max(2.0, 0.1 * step):
        k = int(np.argmax(off[given]))
        raise InputError(f"{where}: boundary point {k} is {off[given][k]:.1f} mm off the tool surface")
    seed_uv = np.zeros(2) if seed_uv is None else np.asarray(seed_uv, float)
    a = np.radians(warp_angle_deg)
    warp_uv = np.array([np.cos(a), np.sin(a)])
    reach = int(np.ceil(1.3 * np.linalg.norm(on - seed, axis=1).max() / step)) + 2
    _check_size((-reach, reach), (-reach, reach), step, where)
    net = build_net(surface, seed, direction, step, (-reach, reach), (-reach, reach), seed_uv, warp_uv)
    outline = _boundary_outline(net, on, where)
    if method == "geodesic":
        return _mesh_on_net(surface, outline, net, target_vertices, where)
    relaxed, info = relax(surface, net, outline, where)
    outline = _boundary_outline(relaxed, on, where)
    return replace(_mesh_on_net(surface, outline, relaxed, target_vertices, where), relaxation=info)


def _boundary_outline(net: Net, on: np.ndarray, where: str) -> Polygon:
    """The flat pattern of a boundary curve on the tool: its points carried back into the net."""
    g = _invert(net, on)
    if not np.all(np.isfinite(g)):
        raise InputError(
            f"{where}: the net cannot reach all of the boundary from the seed (it leaves the tool "
            "or locks on the way); is the boundary larger than the tool?"
        )
    uv = net.origin_uv + net.step * ((g[:, :1] - net.i0) * net.warp_uv + (g[:, 1:] - net.j0) * net.weft_uv)
    outline = shapely.make_valid(Polygon(uv)) if not Polygon(uv).is_valid else Polygon(uv)
    if not isinstance(outline, Polygon) or outline.area <= 0:
        raise InputError(f"{where}: the boundary curve does not enclose one simple region of the tool")
    return outline


def _invert(net: Net, pts: np.ndarray, iters: int = 8) -> np.ndarray:
    """Fractional net coordinates (i, j) of points on the tool, through the bilinear cells (NaN if none)."""
    from scipy.spatial import cKDTree

    x = net.xyz
    c00, c10, c01, c11 = x[:-1, :-1], x[1:, :-1], x[:-1, 1:], x[1:, 1:]
    centres = (c00 + c10 + c01 + c11) / 4
    ok = np.all(np.isfinite(centres), axis=2)
    ci, cj = np.nonzero(ok)
    tree = cKDTree(centres[ok])
    k = min(6, len(ci))
    _d, cand = tree.query(pts, k=k)
    cand = cand.reshape(len(pts), k)
    best = np.full((len(pts), 2), np.nan)
    best_r = np.full(len(pts), np.inf)
    for m in range(k):
        ii, jj = ci[cand[:, m]], cj[cand[:, m]]
        p00, p10, p01, p11 = c00[ii, jj], c10[ii, jj], c01[ii, jj], c11[ii, jj]
        ab = np.full((len(pts), 2), 0.5)
        for _ in range(iters):
            a, b = ab[:, :1], ab[:, 1:]
            f = (1 - a) * (1 - b) * p00 + a * (1 - b) * p10 + (1 - a) * b * p01 + a * b * p11 - pts
            da = (1 - b) * (p10 - p00) + b * (p11 - p01)
            db = (1 - a) * (p01 - p00) + a * (p11 - p10)
            jac = np.stack([da, db], axis=2)  # (n, 3, 2)
            jt = np.transpose(jac, (0, 2, 1))
            ab = ab - np.linalg.solve(jt @ jac + 1e-12 * np.eye(2), (jt @ f[:, :, None]))[:, :, 0]
        a, b = ab[:, :1], ab[:, 1:]
        res = np.linalg.norm(
            (1 - a) * (1 - b) * p00 + a * (1 - b) * p10 + (1 - a) * b * p01 + a * b * p11 - pts, axis=1
        )
        inside = np.all((ab > -0.02) & (ab < 1.02), axis=1)
        better = inside & (res < best_r)
        best[better] = np.column_stack([ii + ab[:, 0], jj + ab[:, 1]])[better]
        best_r[better] = res[better]
    return best


def _mesh_on_net(
    surface: TriSurface,
    outline: Polygon,
    net: Net,
    target_vertices: int,
    where: str,
    trim: Trim | None = None,
) -> Drape:
    """The flat outline triangulated (UV, mm) and carried onto the net (bilinear in its cell), then the tool.

    ``trim``: the outline is already cut at the tool's edge; its points there lie in cells partly off
    the tool (virtual corners), and a point on a cell side may use either cell that is whole."""
    uv, faces = meshing.triangulate_polygon(outline, target_vertices)
    g = net.grid_uv(uv)
    x = net.xyz
    p = bilinear(x, g)
    missing = ~np.all(np.isfinite(p), axis=1)
    if trim is not None and missing.any():  # a point on the side of a whole cell: take that cell
        for di, dj in ((-1, 0), (0, -1), (-1, -1)):
            m = np.flatnonzero(missing)
            gm = g[m]
            ci = np.floor(gm[:, 0]).astype(int) + di
            cj = np.floor(gm[:, 1]).astype(int) + dj
            near = (gm[:, 0] - np.floor(gm[:, 0]) < 1e-6 if di else True) & (
                gm[:, 1] - np.floor(gm[:, 1]) < 1e-6 if dj else True
            )
            q = bilinear(x, gm, ci, cj)
            fix = near & np.all(np.isfinite(q), axis=1)
            p[m[fix]] = q[fix]
            missing[m[fix]] = False
    if missing.any():
        k = int(np.flatnonzero(missing)[0])
        raise InputError(
            f"{where}: the ply does not fit on the tool: the net leaves the tool surface (or locks) "
            f"before flat point ({uv[k, 0]:.0f}, {uv[k, 1]:.0f}) mm; is the boundary larger than "
            "the tool, or the seed too near its edge?"
        )
    verts, _f, _h = surface.project(p)
    cell_shear = net.cell_shear_deg()
    cen = net.grid_uv(uv[faces].mean(axis=1))
    fi = np.clip(np.floor(cen[:, 0]).astype(int), 0, cell_shear.shape[0] - 1)
    fj = np.clip(np.floor(cen[:, 1]).astype(int), 0, cell_shear.shape[1] - 1)
    shear = cell_shear[fi, fj]
    on = net.on_tool
    nodes = x[on][::7]  # a sample: the closure already put every node on the tool
    _q, _f2, hts = surface.project(nodes)
    inside = _cells_in(outline, net)
    if trim is not None:  # only the cells that touch the tool carry the ply
        inside &= on[:-1, :-1] | on[1:, :-1] | on[:-1, 1:] | on[1:, 1:]
    max_shear = float(np.nanmax(np.abs(cell_shear[inside]))) if inside.any() else 0.0
    return Drape(verts, faces, uv, shear, net, max_shear, float(np.abs(hts).max(initial=0.0)), outline, trim)


def _cells_in(outline: Polygon, net: Net) -> np.ndarray:
    """Cells of the net that overlap the ply (their centre within half a diagonal of it)."""
    ni, nj = net.xyz.shape[0] - 1, net.xyz.shape[1] - 1
    ci, cj = np.meshgrid(np.arange(ni) + 0.5 - net.i0, np.arange(nj) + 0.5 - net.j0, indexing="ij")
    uv = net.origin_uv + net.step * (ci.reshape(-1, 1) * net.warp_uv + cj.reshape(-1, 1) * net.weft_uv)
    grown = outline.buffer(0.5 * net.step)
    return shapely.contains_xy(grown, uv[:, 0], uv[:, 1]).reshape(ni, nj)
