"""Certified clearance of two sides over a time range, interval by interval, many instants at once.

The motion is piecewise linear in joint space (core.motion.trajectory): within one key segment of both
robots no point of primitive i moves faster than v_i (:mod:`.bodies`), so for a pair p = (i, j) of
primitives d_p(t) ≥ D_p(a) − V_p·(t − a) and d_p(t) ≥ D_p(b) − V_p·(b − t) over an interval a..b inside
the segment, V_p = v_i + v_j, D_p any lower bound of the pair's distance at the ends (exact, or the
bounding sphere of one against the other's box). The least of the larger of the two lines,

    L_p = max(D_p(a) − V_p·x, D_p(b) − V_p·(Δ − x)),  x = clip((D_p(a) − D_p(b) + V_p·Δ) / 2V_p, 0, Δ),

bounds d_p over the whole interval, and min_p L_p bounds the clearance: an interval with min_p L_p above
the threshold is proven clear, with no sample inside it. An interval that is not is first tightened (exact
distances at its ends for the pairs whose L_p is at or below the threshold), then halved; one shorter
than :data:`CONTACT_STEP_S` with an end in contact is part of a contact range, one still unproven after
halving to :data:`MIN_STEP_S` is reported as a contact too (never passed over). Every step is numpy over
all the intervals and pairs of a round at once: the robots' poses at all new instants in one call per
joint (:func:`.bodies.poses_at`), the sphere bounds of all pairs, the exact distances of the pairs that
need them. The minimum clearance is then bracketed: the intervals whose bound lies more than the tolerance
below the least exact clearance sampled are halved until none does (a few rounds). docs/safety.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .advance import CONTACT_STEP_S, merge_ranges
from .bodies import Poses, RobotBodies, poses_at, segment_speeds
from .geometry import box_box, box_triangle, box_triangle_bounds

#: the clearance's minimum is bracketed this tightly (m)
TOLERANCE_M = 0.001
#: an interval still unproven at this length is reported as a contact (s): 0.02 / 2^6
MIN_STEP_S = CONTACT_STEP_S / 64
#: the longest first interval (s): shorter ones are proven in fewer halvings
FIRST_STEP_S = 0.5
#: first intervals handled together (bounds the arrays: intervals x pairs)
CHUNK = 192
#: ... fewer where the pairs are many (the tool: a box against every group): a chunk's arrays hold its
#: instants, which halving multiplies near the tool, times the pairs
CHUNK_PAIRS = 192 * 1024
#: rounds of halving for the minimum's bracket
BRACKET_ROUNDS = 10
#: a triangle is skipped where its lower bound is within this of the group's best upper bound (m): the
#: group's distance is then exact to this, and ties (a box above a flat part of the tool) cost nothing
SKIP_M = 1e-9
#: rounds of one exact distance per group, least lower bound first, before the rest of a group's
#: candidates are computed together
PICK_ROUNDS = 3
#: the kept chunks' arrays are bracketed early past this size (bytes): a long plan's motion would
#: otherwise hold every interval near its least clearance until the end (gigabytes at 120 plies)
KEPT_BYTES = 200_000_000
#: exact distances per numpy call (box_box holds 144 edge pairs per box pair)
EXACT_CHUNK = 20_000
#: instants whose bounds are computed together
POINTS_CHUNK = 128
#: (box, tool group) pairs per call: each opens the group's triangles (dozens) for their bounds
GROUP_CHUNK = 2_000


class Side(Protocol):
    """One side of a pair: its primitives' poses at instants, their speed bounds, where they change."""

    labels: tuple[str, ...]

    def poses(self, t: np.ndarray) -> Poses: ...

    def speeds(self, a: np.ndarray) -> np.ndarray:
        """(m, P) speed bound (m/s) of each primitive over the interval starting at each of ``a`` (an
        interval never crosses a key)."""
        ...

    @property
    def keys(self) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class Moving:
    """Some of a robot's boxes; ``common=False`` leaves the carriage out of the bound (a robot against
    itself)."""

    bodies: RobotBodies
    index: np.ndarray
    common: bool = True
    _table: list = field(default_factory=list, repr=False)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(self.bodies.names[i] for i in self.index)

    @property
    def keys(self) -> np.ndarray:
        return self.bodies.traj.times

    def poses(self, t: np.ndarray) -> Poses:
        p = poses_at(self.bodies, t)
        return Poses(p.centre[:, self.index], p.axes[:, self.index], p.half[:, self.index])

    def speeds(self, a: np.ndarray) -> np.ndarray:
        times = self.bodies.traj.times
        if len(times) < 2:
            return np.zeros((len(a), len(self.index)))
        if not self._table:
            self._table.append(segment_speeds(self.bodies, self.common)[:, self.index])
        table = self._table[0]
        k = np.clip(np.searchsorted(times, a, side="right") - 1, 0, len(times) - 2)
        held = (a < times[0]) | (a >= times[-1])  # before the first key and after the last: no motion
        return np.where(held[:, None], 0.0, table[k])


@dataclass(frozen=True, eq=False)
class Fixed:
    """Fixed boxes (the table's top)."""

    pose: Poses  # n = 1
    labels: tuple[str, ...]
    keys: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def poses(self, t: np.ndarray) -> Poses:
        return self.pose

    def speeds(self, a: np.ndarray) -> np.ndarray:
        return np.zeros((len(a), len(self.labels)))


@dataclass(frozen=True, eq=False)
class Mesh:
    """A fixed triangle mesh (the tool), its triangles in groups on a grid of ``cell`` m: a box's distance
    to a group's ball (centre, radius holding all its vertices) bounds its distance to every triangle of
    the group, so the pairs are (box, group) and a group's triangles are opened only where needed."""

    triangles: np.ndarray  # (T, 3, 3)
    centres: np.ndarray  # (G, 3)
    radii: np.ndarray  # (G,)
    members: tuple[np.ndarray, ...]
    labels: tuple[str, ...]
    vertex: np.ndarray  # (G, 3) a vertex of each group: its distance from a box's centre is an upper bound
    centroid: np.ndarray  # (T, 3) each triangle's centroid
    radius: np.ndarray  # (T,) each triangle's reach from its centroid
    keys: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def of(cls, triangles: np.ndarray, cell: float) -> Mesh:
        cells = np.floor(triangles.mean(axis=1) / cell).astype(int)
        _, inverse = np.unique(cells, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        members = tuple(np.nonzero(inverse == g)[0] for g in range(int(inverse.max()) + 1))
        centres = np.array([triangles[m].reshape(-1, 3).mean(axis=0) for m in members])
        radii = np.array(
            [
                np.linalg.norm(triangles[m].reshape(-1, 3) - c, axis=1).max()
                for m, c in zip(members, centres, strict=True)
            ]
        )
        vertex = np.array([triangles[m[0], 0] for m in members])
        centroid = triangles.mean(axis=1)
        radius = np.linalg.norm(triangles - centroid[:, None], axis=2).max(axis=1)
        return cls(triangles, centres, radii, members, ("",) * len(members), vertex, centroid, radius)

    def speeds(self, a: np.ndarray) -> np.ndarray:
        return np.zeros((len(a), len(self.labels)))


def _point_box(p: np.ndarray, centre: np.ndarray, axes: np.ndarray, half: np.ndarray) -> np.ndarray:
    """(n, A, B) distances of points ``p`` (n or 1, B, 3) to boxes (n, A) (0 inside): the points into
    each box's frame as one batched matrix product."""
    rows = np.swapaxes(axes, -1, -2)  # (n, A, 3, 3): a box's axes as rows
    local = rows @ np.swapaxes(p, -1, -2)[:, None] - rows @ centre[..., None]  # (n, A, 3, B)
    out = np.maximum(np.abs(local) - half[..., None], 0.0)
    return np.sqrt(np.einsum("naib,naib->nab", out, out))


@dataclass(frozen=True, eq=False)
class _Pair:
    """The geometry of a pair of sides: cheap lower bounds and exact distances of primitive pairs."""

    a: Side
    b: Side

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.a.labels), len(self.b.labels)

    def lower(self, pa: Poses, pb: Poses | None) -> np.ndarray:
        """(n, Pa·Pb) lower bounds: the other's bounding sphere against the box, both ways (against a
        mesh: the group's ball against the box)."""
        n = len(pa.centre)
        if isinstance(self.b, Mesh):
            low = _point_box(self.b.centres[None], pa.centre, pa.axes, pa.half) - self.b.radii[None, None]
            return np.maximum(low, 0.0).reshape(n, -1)
        cb = np.broadcast_to(pb.centre, (n, *pb.centre.shape[1:]))
        ab = np.broadcast_to(pb.axes, (n, *pb.axes.shape[1:]))
        hb = np.broadcast_to(pb.half, (n, *pb.half.shape[1:]))
        one = _point_box(cb, pa.centre, pa.axes, pa.half) - np.linalg.norm(hb, axis=-1)[:, None, :]
        two = _point_box(pa.centre, cb, ab, hb) - pa.radius[:, None, :]
        return np.maximum(np.maximum(one, np.swapaxes(two, 1, 2)), 0.0).reshape(n, -1)

    def upper(self, pa: Poses, pb: Poses | None) -> np.ndarray:
        """(n, Pa·Pb) upper bounds: the distance between the boxes' centres (against a mesh: from the box's
        centre to a vertex of the group). With the lower bounds they tell which exact distances can help."""
        n = len(pa.centre)
        other = self.b.vertex[None] if isinstance(self.b, Mesh) else pb.centre
        gap = pa.centre[:, :, None] - other[:, None]
        return np.sqrt(np.einsum("nabi,nabi->nab", gap, gap)).reshape(n, -1)

    def exact(self, pa: Poses, pb: Poses | None, n: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Exact distances of primitive pairs ``p`` (flat index) at instants ``n``."""
        out = np.empty(len(n))
        i, j = np.divmod(p, self.shape[1])
        step = GROUP_CHUNK if isinstance(self.b, Mesh) else EXACT_CHUNK
        for s in range(0, len(n), step):
            sl = slice(s, s + step)
            boxes = pa.boxes(n[sl], i[sl])
            if isinstance(self.b, Mesh):
                out[sl] = self._to_mesh(boxes, j[sl])
            else:
                out[sl] = box_box(boxes, pb.boxes(n[sl], j[sl]))
        return out

    def _to_mesh(self, boxes, groups: np.ndarray) -> np.ndarray:
        """Per (box, group), the least exact distance to the group's triangles. Each triangle's cheap
        bounds (its ball, its intervals on the box's axes and its normal; its nearest vertex) come first:
        a triangle whose lower bound exceeds some upper bound of the group cannot hold the least and is
        skipped, so the exact distance is computed for few of them (exact to :data:`SKIP_M`)."""
        mesh = self.b
        members = [mesh.members[g] for g in groups]
        sizes = np.array([len(m) for m in members])
        idx = np.concatenate(members)
        rep = np.repeat(np.arange(len(groups)), sizes)
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        tri = mesh.triangles[idx]
        b = boxes.take(rep)
        centroid, radius = mesh.centroid[idx], mesh.radius[idx]
        local = np.einsum("nij,ni->nj", b.axes, centroid - b.centre)
        ball = np.linalg.norm(np.maximum(np.abs(local) - b.half, 0.0), axis=1) - radius
        low, vertex = box_triangle_bounds(b, tri)
        low = np.maximum(low, ball)
        # the group's upper bound: first its nearest vertex, then the exact distances of its triangles
        # in the order of their lower bounds, one per group a round; a triangle whose lower bound is not
        # below the group's best so far cannot hold the least
        high = np.minimum.reduceat(vertex, starts)
        d = np.full(len(idx), np.inf)
        left = np.ones(len(idx), bool)
        for _ in range(PICK_ROUNDS):
            left &= low < high[rep] - SKIP_M
            if not left.any():
                break
            at = starts + _argmin_at(np.where(left, low, np.inf), starts, sizes)
            pick = at[left[at]]
            d[pick] = _box_triangle(b, tri, pick)
            left[pick] = False
            high = np.minimum(high, np.minimum.reduceat(d, starts))
        rest = np.nonzero(left & (low < high[rep] - SKIP_M))[0]
        d[rest] = _box_triangle(b, tri, rest)
        return np.minimum(np.minimum.reduceat(d, starts), high)


def _box_triangle(b, tri: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Exact distances of the box-triangle pairs ``rows``, EXACT_CHUNK at a time: a pair's edge pairs
    take a few kilobytes of temporaries, and a box near the tool opens dozens of triangles."""
    out = np.empty(len(rows))
    for s in range(0, len(rows), EXACT_CHUNK):
        r = rows[s : s + EXACT_CHUNK]
        out[s : s + EXACT_CHUNK] = box_triangle(b.take(r), tri[r])
    return out


def _argmin_at(values: np.ndarray, starts: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Per run values[starts[k]:starts[k] + sizes[k]] (consecutive, non-empty), the offset of its least."""
    best = np.minimum.reduceat(values, starts)
    rep = np.repeat(np.arange(len(starts)), sizes)
    at = np.arange(len(values)) - starts[rep]
    return np.minimum.reduceat(np.where(values == best[rep], at, len(values)), starts)


def _cone(da: np.ndarray, db: np.ndarray, v: np.ndarray, span: np.ndarray) -> np.ndarray:
    """Per pair, the least over the interval of the larger of the two lines from its ends (module doc):
    where they cross inside the interval, their crossing, (da + db - v span) / 2; else the lower end's
    line at the far end, max(da, db) - v span; the larger of the two is the one that applies."""
    reach = v * span[:, None]
    return np.maximum(np.maximum(da, db) - reach, 0.5 * (da + db - reach))


@dataclass
class _Points:
    """The instants evaluated: poses of both sides, per pair a lower bound and (NaN where not computed)
    the exact distance."""

    t: np.ndarray
    pa: Poses
    pb: Poses | None
    low: np.ndarray
    exact: np.ndarray
    high: np.ndarray  # (n, Pa·Pb) upper bounds

    @property
    def nbytes(self) -> int:
        poses = [self.pa] + ([self.pb] if self.pb is not None else [])
        return self.low.nbytes * 3 + sum(p.centre.nbytes + p.axes.nbytes + p.half.nbytes for p in poses)

    def best(self, n: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
        """(len(n), Pa·Pb) the best lower bound known at instants ``n`` (of pairs ``cols``; None: all):
        exact where computed."""
        at = n if cols is None else np.ix_(n, cols)
        e = self.exact[at]
        return np.where(np.isnan(e), self.low[at], e)

    def upper(self, n: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
        return self.high[n if cols is None else np.ix_(n, cols)]


def _rows(p: Poses, start: int) -> Poses:
    """Instants ``start`` .. + POINTS_CHUNK of ``p`` (a fixed side's one instant as it is)."""
    if len(p.centre) == 1:
        return p
    sl = slice(start, start + POINTS_CHUNK)
    return Poses(p.centre[sl], p.axes[sl], p.half[sl])


def _cat(a: Poses, b: Poses) -> Poses:
    return Poses(
        *(np.concatenate([x, y]) for x, y in ((a.centre, b.centre), (a.axes, b.axes), (a.half, b.half)))
    )


@dataclass
class Outcome:
    """One pair of sides over the time range: the least clearance sampled (a real instant, its parts),
    the certified lower bound over the range, contact ranges and the instants evaluated."""

    min_d: float
    min_t: float
    parts: tuple[str, str]
    lower_bound: float
    contacts: list[tuple[float, float, list[str]]]
    evaluations: int


class _Sweep:
    def __init__(self, a: Side, b: Side, threshold: float):
        self.pair = _Pair(a, b)
        self.threshold = threshold
        self.fixed_b = (
            None if isinstance(b, Mesh) else (b.poses(np.zeros(1)) if isinstance(b, Fixed) else None)
        )
        self.evaluations = 0

    def points(self, t: np.ndarray) -> _Points:
        self.evaluations += len(t)
        pa = self.pair.a.poses(t)
        pb = None if isinstance(self.pair.b, Mesh) else (self.fixed_b or self.pair.b.poses(t))
        low, high = np.empty((len(t), np.prod(self.pair.shape))), np.empty((len(t), np.prod(self.pair.shape)))
        for s in range(0, len(t), POINTS_CHUNK):  # the bounds' temporaries hold 3 floats per pair
            sa, sb = _rows(pa, s), None if pb is None else _rows(pb, s)
            low[s : s + POINTS_CHUNK], high[s : s + POINTS_CHUNK] = (
                self.pair.lower(sa, sb),
                self.pair.upper(sa, sb),
            )
        return _Points(t, pa, pb, low, np.full(low.shape, np.nan), high)

    def add(self, pts: _Points, t: np.ndarray) -> np.ndarray:
        """Evaluate ``t`` and append; their indices."""
        if not len(t):
            return np.zeros(0, int)
        new = self.points(t)
        start = len(pts.t)
        pts.t = np.concatenate([pts.t, new.t])
        pts.pa = _cat(pts.pa, new.pa)
        if pts.pb is not None and self.fixed_b is None:
            pts.pb = _cat(pts.pb, new.pb)
        pts.low = np.concatenate([pts.low, new.low])
        pts.exact = np.concatenate([pts.exact, new.exact])
        pts.high = np.concatenate([pts.high, new.high])
        return np.arange(start, len(pts.t))

    def fill(self, pts: _Points, n: np.ndarray, p: np.ndarray) -> None:
        """Exact distances where missing at (instant n, pair p)."""
        if not len(n):
            return
        key = np.unique(n * pts.low.shape[1] + p)
        n, p = np.divmod(key, pts.low.shape[1])
        todo = np.isnan(pts.exact[n, p])
        n, p = n[todo], p[todo]
        if len(n):
            pts.exact[n, p] = self.pair.exact(pts.pa, pts.pb, n, p)

    def clearance(self, pts: _Points, n: np.ndarray) -> np.ndarray:
        """The exact clearance at instants ``n``: exact distances for every pair whose lower bound does not
        exceed the least exact one found (the lowest bounds first)."""
        low = pts.low[n]
        first = np.argpartition(low, 3, axis=1)[:, :4] if low.shape[1] > 4 else np.argsort(low, axis=1)
        rows = np.repeat(np.arange(len(n)), first.shape[1])
        self.fill(pts, n[rows], first.ravel())
        best = np.nanmin(pts.exact[n], axis=1)
        r, p = np.nonzero(low <= best[:, None] + 1e-12)
        self.fill(pts, n[r], p)
        return np.nanmin(np.where(low <= best[:, None] + 1e-12, pts.exact[n], np.inf), axis=1)

    def least(self, pts: _Points, n: np.ndarray) -> tuple[float, float, tuple[str, str]]:
        """The least exact clearance over instants ``n``: (distance, time, parts)."""
        if not len(n):
            return (math.inf, 0.0, ("", ""))
        d = self.clearance(pts, n)
        k = int(np.argmin(d))
        row = np.where(pts.low[n[k]] <= d[k] + 1e-12, pts.exact[n[k]], np.inf)
        i, j = divmod(int(np.nanargmin(row)), self.pair.shape[1])
        return (float(d[k]), float(pts.t[n[k]]), (self.pair.a.labels[i], self.pair.b.labels[j]))

    def touching(self, pts: _Points, ends: tuple[int, int]) -> set[str]:
        """The part pairs within the threshold at the ends of a contact interval."""
        out = set()
        la, lb = self.pair.a.labels, self.pair.b.labels
        for n in ends:
            p = np.nonzero(pts.low[n] <= self.threshold)[0]
            self.fill(pts, np.full(len(p), n), p)
            for q in np.nonzero(pts.exact[n] <= self.threshold)[0]:
                i, j = divmod(int(q), len(lb))
                out.add(f"{la[i]}/{lb[j]}" if lb[j] else la[i])
        return out

    def refine(self, pts: _Points, ia: np.ndarray, ib: np.ndarray, target: float, rounds: int):
        """Halve intervals (ia[k], ib[k]) until each is proven above ``target``, is a contact, or is too
        short; returns the intervals left with their bounds, and the contact and unproven ones. A pair
        proven over an interval is proven over its halves, so after each round only the pairs some
        interval has not proven are followed, each interval keeping the least bound of the others
        (``floor``): on the tool most of a box's groups are proven in the first round."""
        done_a, done_b, done_l = [], [], []
        contact, unproven = [], []
        s, pair = target, self.pair
        i_all, j_all = np.divmod(np.arange(pts.low.shape[1]), pair.shape[1])
        cols = None  # all pairs
        floor = np.full(len(ia), np.inf)
        for _round in range(rounds):
            if not len(ia):
                break
            span = pts.t[ib] - pts.t[ia]
            i, j = (i_all, j_all) if cols is None else (i_all[cols], j_all[cols])
            v = pair.a.speeds(pts.t[ia])[:, i] + pair.b.speeds(pts.t[ia])[:, j]
            low = _cone(pts.best(ia, cols), pts.best(ib, cols), v, span)
            bad = low.min(axis=1) <= s
            # exact distances can prove an interval only where the upper bounds would (and near a
            # contact, where they tell it): else it is halved without them
            hope = np.zeros(len(ia), bool)
            if bad.any():
                b = np.nonzero(bad)[0]
                up = _cone(pts.upper(ia[b], cols), pts.upper(ib[b], cols), v[b], span[b]).min(axis=1) > s
                hope[b] = up | (span[b] <= CONTACT_STEP_S + 1e-12)
            if hope.any():  # tighten: exact distances at both ends of the pairs that hold the bound down
                r, p = np.nonzero((low <= s) & hope[:, None])
                p = p if cols is None else cols[p]
                self.fill(pts, np.concatenate([ia[r], ib[r]]), np.concatenate([p, p]))
                low[hope] = _cone(pts.best(ia[hope], cols), pts.best(ib[hope], cols), v[hope], span[hope])
            cert = np.minimum(low.min(axis=1), floor)
            ok = cert > s
            done_a.append(ia[ok]), done_b.append(ib[ok]), done_l.append(cert[ok])
            ia, ib, span, cert, floor, low = ia[~ok], ib[~ok], span[~ok], cert[~ok], floor[~ok], low[~ok]
            if not len(ia):
                break
            touch = (np.nanmin(pts.exact[ia], axis=1, initial=np.inf) <= self.threshold) | (
                np.nanmin(pts.exact[ib], axis=1, initial=np.inf) <= self.threshold
            )
            stop_c = (span <= CONTACT_STEP_S + 1e-12) & touch
            stop_u = ~stop_c & (span <= MIN_STEP_S + 1e-12)
            for m in np.nonzero(stop_c)[0]:
                contact.append((ia[m], ib[m]))
            for m in np.nonzero(stop_u)[0]:
                unproven.append((ia[m], ib[m]))
            keep = ~(stop_c | stop_u)
            done_a.append(ia[~keep]), done_b.append(ib[~keep]), done_l.append(cert[~keep])
            ia, ib, floor, low = ia[keep], ib[keep], floor[keep], low[keep]
            live = (low <= s).any(axis=0)
            if not live.all():  # the pairs proven over every interval left: only their least bound stays
                floor = np.minimum(floor, np.where(live, np.inf, low).min(axis=1))
                cols = np.nonzero(live)[0] if cols is None else cols[live]
            mid = self.add(pts, 0.5 * (pts.t[ia] + pts.t[ib]))
            ia, ib, floor = (
                np.concatenate([ia, mid]),
                np.concatenate([mid, ib]),
                np.concatenate([floor, floor]),
            )
        if len(ia):  # out of rounds: bound them as they are
            span = pts.t[ib] - pts.t[ia]
            i, j = (i_all, j_all) if cols is None else (i_all[cols], j_all[cols])
            v = pair.a.speeds(pts.t[ia])[:, i] + pair.b.speeds(pts.t[ia])[:, j]
            done_a.append(ia), done_b.append(ib)
            done_l.append(
                np.minimum(_cone(pts.best(ia, cols), pts.best(ib, cols), v, span).min(axis=1), floor)
            )
        cat = lambda xs, dt: np.concatenate(xs) if xs else np.zeros(0, dt)  # noqa: E731
        return cat(done_a, int), cat(done_b, int), cat(done_l, float), contact, unproven


def sweep(a: Side, b: Side, t0: float, t1: float, threshold: float = 0.0, tolerance: float = TOLERANCE_M):
    """The clearance of sides ``a`` and ``b`` over ``t0``..``t1``, proven between instants (module doc);
    ``threshold``: the clearance reported as a contact."""
    run = _Sweep(a, b, threshold)
    grid = np.concatenate([a.keys, b.keys, [t0, t1]])
    grid = np.unique(grid[(grid >= t0) & (grid <= t1)])
    steps = np.maximum(np.ceil(np.diff(grid) / FIRST_STEP_S).astype(int), 1)
    grid = np.concatenate(
        [grid[:1]]
        + [np.linspace(x, y, k + 1)[1:] for x, y, k in zip(grid[:-1], grid[1:], steps, strict=True)]
    )
    best = (math.inf, t0, ("", ""))
    ranges: list[tuple[float, float, set[str]]] = []
    kept: list[tuple[_Points, np.ndarray, np.ndarray, np.ndarray]] = []
    dropped = math.inf  # the least bound of the intervals no longer kept for the bracket
    bracketed: list[float] = []
    rounds = int(math.ceil(math.log2(FIRST_STEP_S / MIN_STEP_S))) + 2
    chunk = int(np.clip(CHUNK_PAIRS // max(1, int(np.prod(run.pair.shape))), 16, CHUNK))
    for s in range(0, max(len(grid) - 1, 1), chunk):
        t = grid[s : s + chunk + 1]
        pts = run.points(t)
        if len(t) == 1:
            ia = ib = np.zeros(1, int)
        else:
            ia, ib = np.arange(len(t) - 1), np.arange(1, len(t))
        ia, ib, cert, contact, unproven = run.refine(pts, ia, ib, threshold, rounds)
        for x, y in contact + unproven:
            seen = run.touching(pts, (x, y))
            if not seen:  # unproven and not touching at its ends: name the nearest parts there
                _d, _t, (a, b) = run.least(pts, np.array([x, y]))
                seen = {f"{a}/{b}" if b else a}
            ranges.append((float(pts.t[x]), float(pts.t[y]), seen))
        # the chunk's least clearance: exact at the ends of its lowest bounded intervals
        order = np.argsort(cert)[:4]
        best = min(best, run.least(pts, np.unique(np.concatenate([ia[order], ib[order]]))))
        kept.append((pts, ia, ib, cert))
        kept, low = _prune(kept, best[0], tolerance)
        dropped = min(dropped, low)
        if best[0] <= threshold:  # a contact: nothing to bracket, only the kept bounds count
            bracketed += [float(c.min()) for _p, _a, _b, c in kept if len(c)]
            kept = []
        elif sum(p.nbytes for p, *_ in kept) > KEPT_BYTES:  # a long motion: bracket what is kept now
            best, more = _bracket(run, kept, best, tolerance)
            bracketed += more
            kept = []
    if best[0] > threshold:  # bracket the minimum: halve the intervals bounded too far below it
        kept, low = _prune(kept, best[0], tolerance)
        best, more = _bracket(run, kept, best, tolerance)
        bracketed += [low, *more]
    else:
        bracketed += [float(c.min()) for _p, _a, _b, c in kept if len(c)]
    low = min(best[0], dropped, *bracketed)
    return Outcome(best[0], best[1], best[2], low, merge_ranges(ranges), run.evaluations)


def _bracket(run: _Sweep, kept, best, tolerance: float):
    """Halve the kept intervals bounded more than the tolerance below the least clearance ``best`` (which
    they may lower); the least clearance and the bounds they end with. Sound against any later, lower
    least clearance too: a bound proven against a higher target holds all the more."""
    bracketed = []
    for pts, ia, ib, cert in kept:
        for _round in range(BRACKET_ROUNDS):
            below = cert < best[0] - tolerance
            bracketed.append(float(cert[~below].min()) if (~below).any() else math.inf)
            if not below.any():
                break
            ia, ib, cert, _c, _u = run.refine(pts, ia[below], ib[below], best[0] - tolerance, 1)
            best = min(best, run.least(pts, np.unique(np.concatenate([ia, ib]))))
        bracketed.append(float(cert.min()) if len(cert) else math.inf)
    return best, bracketed


def _prune(kept, best: float, tolerance: float):
    """Only the intervals bounded more than the tolerance below the least clearance are kept for the
    bracket, each chunk with only the instants they end at (a long motion's kept chunks would otherwise
    hold every instant they evaluated); the others' least bound is returned (it counts towards the
    certified lower bound)."""
    out, low = [], math.inf
    for pts, ia, ib, cert in kept:
        below = cert < best - tolerance
        if (~below).any():
            low = min(low, float(cert[~below].min()))
        if below.any():
            out.append(_compact(pts, ia[below], ib[below], cert[below]))
    return out, low


def _compact(pts: _Points, ia: np.ndarray, ib: np.ndarray, cert: np.ndarray):
    """The chunk with only the instants intervals ``ia``..``ib`` end at, the intervals renumbered."""
    used = np.unique(np.concatenate([ia, ib]))
    if len(used) == len(pts.t):
        return pts, ia, ib, cert
    moving_b = pts.pb is not None and len(pts.pb.centre) == len(pts.t)
    pb = Poses(pts.pb.centre[used], pts.pb.axes[used], pts.pb.half[used]) if moving_b else pts.pb
    small = _Points(
        pts.t[used],
        Poses(pts.pa.centre[used], pts.pa.axes[used], pts.pa.half[used]),
        pb,
        pts.low[used],
        pts.exact[used],
        pts.high[used],
    )
    return small, np.searchsorted(used, ia), np.searchsorted(used, ib), cert
