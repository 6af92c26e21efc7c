"""The continuous clearance check of a plan's robot motion, in process, without Blender.

Pairs, as the Blender motion check (``plyteam_addon.sim.checks.Sampler.sample_robots``) tests them, on
the same boxes and the same motion (``core.motion.trajectory``): robot–robot (every box: links, bar,
masts, pads, base and carriage), each robot's links A1..A6 against the table top and against the tool's
mesh (the pads are meant to touch them), and each robot against itself (forearm A4, wrist A5/A6, bar,
masts and pads against its base, carriage and turret A1: ``checks.self_proximal`` / ``self_distal``).
Per pair: contact time ranges with the parts seen, and the minimum clearance, where and when, with its
certified lower bound. With a robot model: joints outside their ranges or faster than their maximum
speeds, and E1 outside its range, at the keys (the motion is linear between keys, so the keys hold the
extremes and each segment's rate is constant). The report has the shape the verify loop reads
(``collisions``, ``self_contacts``, ``sample_s``) plus ``clearance`` and ``limits``.
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...model.sim_options import SimOptions
from ...motion.kinematics import kuka_of_rig
from ...motion.layout import Layout, load_layout
from ...motion.trajectory import trajectories
from .advance import CONTACT_STEP_S, FLOOR_M, TOLERANCE_M, Envelope, advance_pairs
from .bodies import ARM, BODY, GRIPPER, RobotBodies
from .geometry import Boxes, box_box, box_triangle, point_box

SCHEMA = "plyteam.clearance/1"
SELF = "self"
#: parts near a robot's base (the proximal side of a self contact): base, carriage, the A1 turret
PROXIMAL_LINKS = ("A1",)
#: parts that can fold back onto it: forearm A4, wrist A5, A6 (with the bar, masts and pads)
DISTAL_LINKS = ("A4", "A5", "A6")
#: pairs computed exactly first at each instant (by least lower bound): their minimum prunes the rest
FIRST = 12
#: a fixed mesh's triangles are grouped on a grid of this cell size (m) for the broad phase
GROUP_M = 0.25


@dataclass(frozen=True, eq=False)
class Side:
    """One side of a pair: a robot's boxes (a subset) or a fixed obstacle (boxes or triangles)."""

    name: str
    bodies: RobotBodies | None = None
    index: np.ndarray | None = None  # which of the robot's boxes
    common: bool = True  # the carriage counts (False: a robot against itself)
    boxes: Boxes | None = None  # a fixed box obstacle
    triangles: np.ndarray | None = None  # a fixed mesh (T, 3, 3)
    labels: tuple[str, ...] = ()

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, Any, tuple[str, ...]]:
        """Centres, radii, the primitives and their names at ``t``."""
        if self.bodies is not None:
            b = self.bodies.boxes(t).take(self.index)
            return b.centre, b.radius, b, tuple(self.bodies.names[i] for i in self.index)
        if self.boxes is not None:
            return self.boxes.centre, self.boxes.radius, self.boxes, self.labels
        tri = self.triangles
        c = tri.mean(axis=1)
        return c, np.linalg.norm(tri - c[:, None], axis=2).max(axis=1), tri, self.labels

    def speeds(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Per primitive, the speed bound over the segment after ``t`` and over the one before it (they
        differ at a key); 0 for a fixed obstacle and where the motion holds."""
        if self.bodies is None:
            n = len(self.labels)
            return np.zeros(n), np.zeros(n)
        tr = self.bodies.traj
        zero = np.zeros(len(self.index))
        if len(tr.times) < 2:
            return zero, zero

        def seg(k: int) -> np.ndarray:
            return self.bodies.speeds_cached(k, self.common)[self.index]

        after = seg(tr.segment(t)) if tr.times[0] <= t < tr.times[-1] else zero
        if t <= tr.times[0] or t > tr.times[-1]:
            return after, zero
        k = int(np.searchsorted(tr.times, t, side="left"))  # times[k-1] < t <= times[k]
        return after, seg(k - 1)

    def keys(self) -> np.ndarray:
        return self.bodies.traj.times if self.bodies is not None else np.zeros(0)

    def groups(self) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]] | None:
        """A fixed mesh's triangles in groups (by their centroid's cell on a :data:`GROUP_M` grid): each
        group's ball (centre, radius holding all its vertices) and members; None for other sides."""
        if self.triangles is None:
            return None
        tri = self.triangles
        cell = np.floor(tri.mean(axis=1) / GROUP_M).astype(int)
        _, inverse = np.unique(cell, axis=0, return_inverse=True)
        members = [np.nonzero(inverse.ravel() == g)[0] for g in range(int(inverse.max()) + 1)]
        centres = np.array([tri[m].reshape(-1, 3).mean(axis=0) for m in members])
        radii = np.array(
            [
                np.linalg.norm(tri[m].reshape(-1, 3) - c, axis=1).max()
                for m, c in zip(members, centres, strict=True)
            ]
        )
        return centres, radii, members


def probe(a: Side, b: Side, threshold: float):
    """The pair's clearance at an instant with its envelopes (:class:`.advance.Envelope`): every
    primitive pair gets a lower bound (the other's bounding sphere against the box, both ways between
    two robots' boxes); exact distances where that cannot rule a pair out of the minimum, and for the
    pairs whose lower bound would limit the step most (exact distances only lengthen the step)."""
    static = a.at(0.0) if a.bodies is None else None
    static_b = b.at(0.0) if b.bodies is None else None

    def exact(pa, pb, i, j) -> np.ndarray:
        boxes_a = pa.take(i)
        return box_triangle(boxes_a, pb[j]) if isinstance(pb, np.ndarray) else box_box(boxes_a, pb.take(j))

    def steps(d: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.where(
            v > 0, (d - threshold) / np.where(v > 0, v, 1.0), np.where(d > threshold, np.inf, 0.0)
        )

    def narrow(ca, ra, pa, na, cb, rb, pb, nb, va, va_back, vb, vb_back):
        v = (va[:, None] + vb[None, :]).ravel()
        v_back = (va_back[:, None] + vb_back[None, :]).ravel()
        shape = (len(ca), len(cb))
        lower = point_box(np.broadcast_to(cb[None], (*shape, 3)), pa) - rb[None]
        if not isinstance(pb, np.ndarray):
            lower = np.maximum(
                lower, (point_box(np.broadcast_to(ca[None], (shape[1], shape[0], 3)), pb) - ra[None]).T
            )
        lower = np.maximum(lower.ravel(), 0.0)
        tau = np.minimum(steps(lower, v), steps(lower, v_back))
        n = min(FIRST, len(lower) - 1)
        # against triangles (small, so their balls are close bounds) the step stays with the bounds
        boxes = not isinstance(pb, np.ndarray)
        by_tau = np.argpartition(tau, n)[:FIRST] if boxes else np.zeros(0, int)
        first = np.unique(np.concatenate([np.argpartition(lower, n)[:FIRST], by_tau]))
        dist = lower.copy()
        done = np.zeros(len(lower), bool)
        dist[first] = exact(pa, pb, *np.unravel_index(first, shape))
        done[first] = True
        bound = max(float(dist[first].min()), threshold) + 1e-9
        tau_star = float(np.minimum(steps(dist[first], v[first]), steps(dist[first], v_back[first])).min())
        rest = np.nonzero(~done & ((lower <= bound) | ((tau < tau_star) & boxes)))[0]
        if len(rest):
            dist[rest] = exact(pa, pb, *np.unravel_index(rest, shape))
            done[rest] = True
        i, j = np.unravel_index(np.arange(len(dist)), shape)
        k = int(np.argmin(np.where(done, dist, np.inf)))
        close = np.nonzero(done & (dist <= threshold))[0]
        touching = tuple(sorted({f"{na[i[m]]}/{nb[j[m]]}" if nb[j[m]] else na[i[m]] for m in close}))
        tau_done = np.minimum(steps(dist[done], v[done]), steps(dist[done], v_back[done]))
        return dist, v, v_back, float(dist[k]), (na[i[k]], nb[j[k]]), touching, float(tau_done.min())

    groups = b.groups()

    def at(t: float):
        ca, ra, pa, na = static or a.at(t)
        cb, rb, pb, nb = static_b or b.at(t)
        va, va_back = a.speeds(t)
        vb, vb_back = b.speeds(t)
        if groups is None:
            dist, v, v_back, d, parts, touching, _ = narrow(
                ca, ra, pa, na, cb, rb, pb, nb, va, va_back, vb, vb_back
            )
            ahead, behind = Envelope.of(dist, v, threshold, v_back)
            return d, parts, touching, ahead, behind
        # a fixed mesh: its triangles in groups, each in a ball (centre, radius); a box's distance to the
        # ball bounds its distance to every triangle of the group, so only the groups that could hold the
        # minimum or limit the step are opened
        gc, gr, members = groups
        low_g = np.maximum(point_box(np.broadcast_to(gc[None], (len(ca), len(gc), 3)), pa) - gr[None], 0.0)
        tau_g = np.minimum(steps(low_g, va[:, None]), steps(low_g, va_back[:, None]))
        order = np.unique(
            np.concatenate([np.argsort(low_g.min(axis=0))[:2], np.argsort(tau_g.min(axis=0))[:2]])
        )
        opened = np.zeros(len(gc), bool)
        for _round in range(2):
            opened[order] = True
            idx = np.concatenate([members[g] for g in np.nonzero(opened)[0]])
            dist, v, v_back, d, parts, touching, tau_star = narrow(
                ca,
                ra,
                pa,
                na,
                cb[idx],
                rb[idx],
                pb[idx],
                tuple(nb[m] for m in idx),
                va,
                va_back,
                vb[idx],
                vb_back[idx],
            )
            more = ~opened & (low_g <= max(d, threshold) + 1e-9).any(axis=0)
            if not more.any():
                break
            order = np.nonzero(more)[0]
        closed = ~opened
        if closed.any():
            dist = np.concatenate([dist, low_g[:, closed].ravel()])
            vg = np.broadcast_to(va[:, None], low_g.shape)[:, closed].ravel()
            vg_back = np.broadcast_to(va_back[:, None], low_g.shape)[:, closed].ravel()
            v, v_back = np.concatenate([v, vg]), np.concatenate([v_back, vg_back])
        ahead, behind = Envelope.of(dist, v, threshold, v_back)
        return d, parts, touching, ahead, behind

    return at


def _sides(layout: Layout, bodies: dict[str, RobotBodies]) -> list[tuple[tuple[str, str], Side, Side]]:
    pairs = []
    ids = sorted(bodies)
    every = {r: Side(r, b, np.arange(len(b.names))) for r, b in bodies.items()}
    for n, a in enumerate(ids):
        for b in ids[n + 1 :]:
            pairs.append(((a, b), every[a], every[b]))
    t = layout.table
    sx, sy = t.size
    lo = np.array([[t.center[0] - sx / 2, t.center[1] - sy / 2, t.top_m - 0.05]])
    hi = np.array([[t.center[0] + sx / 2, t.center[1] + sy / 2, t.top_m]])
    table = Side("table", boxes=Boxes.of(lo, hi, np.eye(4)[None]), labels=("",))
    tri = layout.tool_vertices[layout.tool_faces]
    tool = Side("tool", triangles=tri, labels=("",) * len(tri))
    for r in ids:
        b = bodies[r]
        arm = np.array([k for k, kind in enumerate(b.kind) if kind == ARM])
        pairs.append(((r, "table"), Side(r, b, arm), table))
        pairs.append(((r, "tool"), Side(r, b, arm), tool))
        links = {n: k for k, n in enumerate(b.names)}
        near = [k for k, kind in enumerate(b.kind) if kind == BODY] + [
            links[f"{r}_{x}"] for x in PROXIMAL_LINKS
        ]
        far = [links[f"{r}_{x}"] for x in DISTAL_LINKS] + [
            k for k, kind in enumerate(b.kind) if kind == GRIPPER
        ]
        pairs.append(
            ((r, SELF), Side(r, b, np.array(far), common=False), Side(r, b, np.array(near), common=False))
        )
    return pairs


def limits(layout: Layout, bodies: dict[str, RobotBodies]) -> list[dict[str, Any]]:
    """Joint ranges and speeds (a robot with a model) and the E1 range, at the keys: the first violation
    per robot, joint and kind."""
    out = []
    for rid, b in sorted(bodies.items()):
        tr, robot = b.traj, b.traj.robot
        seen: set[tuple[str, str]] = set()

        def add(joint, kind, t, value, limit, unit, rid=rid, seen=seen):
            if (joint, kind) not in seen:
                seen.add((joint, kind))
                out.append(
                    {
                        "robot": rid,
                        "joint": joint,
                        "kind": kind,
                        "time_s": round(float(t), 3),
                        "value": round(float(value), 3),
                        "limit": round(float(limit), 3),
                        "unit": unit,
                    }
                )

        e1 = tr.carriage * 1000
        for k, v in enumerate(e1):
            lo, hi = robot.axis_min_m * 1000, robot.axis_max_m * 1000
            if not lo - 1e-6 <= v <= hi + 1e-6:
                add("E1", "range", tr.times[k], v, lo if v < lo else hi, "mm")
        if robot.model is None:
            continue
        deg = np.array([kuka_of_rig(q) for q in tr.q])
        for n, joint in enumerate(robot.model.joints):
            for k, v in enumerate(deg[:, n]):
                if not joint.holds(float(v), 1e-6):
                    add(
                        joint.name,
                        "range",
                        tr.times[k],
                        v,
                        joint.min_deg if v < joint.min_deg else joint.max_deg,
                        "deg",
                    )
            rate = np.abs(np.diff(deg[:, n])) / np.diff(tr.times)
            over = np.nonzero(rate > joint.speed_deg_s * (1 + 1e-6))[0]
            if len(over):
                k = int(over[0])
                add(joint.name, "speed", tr.times[k], rate[k], joint.speed_deg_s, "deg/s")
    return out


def check_layout(
    layout: Layout, options: SimOptions | None = None, threshold_m: float = 0.0
) -> dict[str, Any]:
    """The clearance report of a layout's motion, keyed at the simulation's frames (``options``)."""
    t_start = time.perf_counter()
    opts = options or SimOptions()
    trajs = trajectories(layout, opts.fps, opts.time_scale, opts.settle_s)
    bodies = {r: RobotBodies.of(tr) for r, tr in trajs.items()}
    spf = opts.time_scale / opts.fps
    end = (1 + int(round(float(layout.plan["makespan_s"]) / spf)) + 6 - 1) * spf  # the scene's last frame
    collisions, self_contacts, clearance = [], [], []
    evaluations = 0
    for between, a, b in _sides(layout, bodies):
        keys = np.concatenate([a.keys(), b.keys()])
        res = advance_pairs(
            probe(a, b, threshold_m),
            keys,
            0.0,
            end,
            threshold_m,
        )
        evaluations += res.evaluations
        m = res.minimum
        clearance.append(
            {
                "between": list(between),
                "min_mm": round(1000 * m.d, 1),
                "lower_bound_mm": round(1000 * max(res.lower_bound, 0.0), 1),
                "time_s": round(m.t, 3),
                "parts": [p for p in m.parts if p],
                "evaluations": res.evaluations,
            }
        )
        for t0, t1, parts in res.contacts:
            if between[1] == SELF:
                self_contacts.append(
                    {"robot": between[0], "time_s": [round(t0, 3), round(t1, 3)], "parts_seen": parts[:12]}
                )
            else:
                collisions.append(
                    {
                        "between": list(between),
                        "time_s": [round(t0, 3), round(t1, 3)],
                        "parts_seen": parts[:12],
                    }
                )
    lim = limits(layout, bodies)
    return {
        "schema": SCHEMA,
        "plan": str(layout.plan_path),
        "method": "conservative advancement on the rig's boxes (docs/safety.md)",
        "fps": opts.fps,
        "time_scale": opts.time_scale,
        "threshold_mm": round(1000 * threshold_m, 3),
        "floor_mm": round(1000 * FLOOR_M, 3),
        "tolerance_mm": round(1000 * TOLERANCE_M, 3),
        "sample_s": CONTACT_STEP_S,
        "evaluations": evaluations,
        "collisions": collisions,
        "self_contacts": self_contacts,
        "clearance": clearance,
        "limits": lim,
        "ok": not collisions and not self_contacts and not lim,
        "timings_s": {"total_s": round(time.perf_counter() - t_start, 3)},
    }


def check_plan(
    plan_path: str | Path, options: SimOptions | None = None, threshold_m: float = 0.0
) -> dict[str, Any]:
    """The clearance report of a plan file."""
    return check_layout(load_layout(plan_path, cloth=False), options, threshold_m)


def clearance_check(doc: dict[str, Any], plan_path: Path) -> dict[str, Any]:
    """A ``check`` for ``core.planning.verify.verify_loop``: the plan document (its relative paths
    resolving from ``plan_path``) checked in this process."""
    from ...model.plan import resolve

    body = dict(doc)
    for key in ("plybook", "cell"):
        p = resolve(doc, plan_path, key)
        body[key] = None if p is None else str(p)
    with tempfile.TemporaryDirectory(prefix="plyteam-clearance-") as tmp:
        path = Path(tmp) / "plan.json"
        path.write_text(json.dumps(body), encoding="utf-8")
        report = check_plan(path)
    report["plan"] = str(plan_path)
    return report
