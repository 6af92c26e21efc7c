"""The workspace model's phase envelopes from the rig's own bodies (issue 20, items 1 and 4).

The planners keep two robots' phases apart when their envelopes come closer than the safety distance
(:func:`core.checks.workspace.phase_conflicts`). Measured on straight links from the shoulder to the
gripper points, the envelopes missed what the continuous check (core.checks.clearance) measures: the
rig's links A1..A6, the bar, the masts and the snake pads, which reach beyond those points, and its
return path, which is not the straight retraction. The planner then planned with one arm and the check
measured another, and the verify loop learnt the difference pair by pair.

Here each phase segment's envelope is built from the very bodies the check moves. The motion of one
option's phases does not depend on when they happen, so it is taken once per (ply, option) from a
one-ply plan of that option (pick at 0, place, return: :func:`core.model.schedule.cycle_actions`), laid
out and keyed by the same code as the check (``core.motion.layout``, ``core.motion.trajectory`` at the
check's frame rate) and remembered (:data:`_CACHE`). Per robot and phase segment the envelope is one
axis-aligned box per rig box (every box: links, base and carriage, bar, masts, pads), and their hull.

Conservative over the whole segment, on the check's own speed bound (docs/safety.md): the segment's
time range, widened by :data:`WIDEN_FRAMES` key frames on each side (the rig keys whole frames, so a
real plan's keys sit up to a frame from the one-ply plan's, relative to the action's start), is
extended to the whole key intervals it touches (a phase that lasts longer in a real plan, a hold or a
wait at the tool, only slows the motion along the same key interval). Each key interval is cut into
sub-steps so short that every box's speed bound (:meth:`RobotBodies.speeds`) times half a sub-step is at
most :data:`STEP_MM`: any point of a box lies, at any instant of a sub-step, within that distance of
where it was at one of the sub-step's two ends; so each box's boxes at the sub-steps' ends, grown by its
bound times half the sub-step, hold every position it takes. While the robot holds a ply (hold,
transport, drape) its gripper boxes grow by the ply's reach (``Option.payload_mm``).

An instance without the rig's inputs (``Instance.meta`` names no plybook and cell: hand-made
instances) keeps the straight-link envelopes of core.checks.workspace.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from ..model.instance import Instance, Option, Region
from ..model.schedule import Schedule, cycle_actions
from ..model.sim_options import SimOptions

#: what a box may move between two instants whose boxes are taken (mm): bounds the growth of each box
STEP_MM = 20.0
#: key frames the segment's time range is widened by on each side (a real plan's keys against the
#: one-ply plan's: each rounded to a whole frame from a different start)
WIDEN_FRAMES = 1.0
#: at most this many sub-steps per key interval (a speed bound beyond it grows the boxes instead)
MAX_SUBSTEPS = 400
#: one box per rig box holds at most this much of its motion (mm): the union follows the swept volume
CHUNK_MM = 400.0
#: the held phases (the gripper boxes carry the ply's reach)
HELD = ("hold", "transport", "drape")


@dataclass(frozen=True, eq=False)
class PartBoxes:
    """One robot's envelope over one phase segment: axis-aligned boxes (world mm), each holding one rig
    box over a short piece of the segment (:data:`CHUNK_MM` of motion at most), so that the union
    follows the swept volume instead of one box around it."""

    names: tuple[str, ...]  # the rig's boxes
    lo: np.ndarray  # (M, 3)
    hi: np.ndarray
    body: np.ndarray  # (M,) index into ``names``

    @property
    def hull(self) -> Region:
        return Region(tuple(map(float, self.lo.min(axis=0))), tuple(map(float, self.hi.max(axis=0))))

    @cached_property
    def bodies(self) -> tuple[np.ndarray, np.ndarray]:
        """(P, 3) lo and hi: each rig box's hull over the segment."""
        lo = np.full((len(self.names), 3), np.inf)
        hi = -lo
        np.minimum.at(lo, self.body, self.lo)
        np.maximum.at(hi, self.body, self.hi)
        return lo, hi

    def distance(self, other: PartBoxes, below: float = math.inf) -> tuple[float, str, str]:
        """The least distance between a box of this and a box of ``other`` (mm), with the rig boxes
        named; exact where it is below ``below``, else a lower bound at least ``below``. A box farther
        than ``below`` from every rig box's hull of the other side cannot be closer to any of its
        boxes: those are left out first."""
        (alo, ahi), (blo, bhi) = self.bodies, other.bodies
        ok_a, ok_b = np.isfinite(alo[:, 0]), np.isfinite(blo[:, 0])
        ia = np.nonzero(_gaps(self.lo, self.hi, blo[ok_b], bhi[ok_b]).min(axis=1) < below)[0]
        ib = np.nonzero(_gaps(other.lo, other.hi, alo[ok_a], ahi[ok_a]).min(axis=1) < below)[0]
        if not len(ia) or not len(ib):
            return below, "", ""
        d = _gaps(self.lo[ia], self.hi[ia], other.lo[ib], other.hi[ib])
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        return float(d[i, j]), self.names[self.body[ia[i]]], other.names[other.body[ib[j]]]


#: (id of one envelope, id of the other, safety distance) -> least distance (envelopes stay in _CACHE)
_PAIRS: dict[tuple[int, int, float], float] = {}


def pair_gap(a: PartBoxes, b: PartBoxes, below: float) -> float:
    """:meth:`PartBoxes.distance` of two cached envelopes, remembered (every planner, the bound and the
    repair ask for the same pairs)."""
    key = (id(a), id(b), below)
    hit = _PAIRS.get(key)
    if hit is None:
        hit = _PAIRS[key] = a.distance(b, below)[0]
    return hit


def _gaps(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> np.ndarray:
    """(A, B) distances between two sets of axis-aligned boxes."""
    gap = np.maximum(0.0, np.maximum(alo[:, None], blo[None]) - np.minimum(ahi[:, None], bhi[None]))
    return np.sqrt((gap * gap).sum(axis=2))


#: ``Instance.meta`` key and value that ask for the rig's bodies as the workspace envelopes (opt-in:
#: ``plyteam plan --workspace-envelopes rig``; their conflict pairs cost minutes of CPU on a 23-ply book)
ENVELOPES_KEY, RIG = "workspace_envelopes", "rig"


def sources(instance: Instance) -> tuple[Path, Path] | None:
    """The plybook and cell the instance came from, if it asks for the rig's envelopes and names both
    (the rig needs them)."""
    if instance.meta.get(ENVELOPES_KEY) != RIG:
        return None
    book, cell = instance.meta.get("plybook"), instance.meta.get("cell")
    if not book or not cell:
        return None
    return Path(book), Path(cell)


#: (plybook, cell, their mtimes, ply, the option's repr, robot) -> the phase segments' part boxes
_CACHE: dict[tuple, dict[tuple[str, int], PartBoxes]] = {}


def _one_ply_schedule(instance: Instance, ply: str, opt: Option) -> tuple[Instance, Schedule]:
    """The option alone, from time 0: pick, place right after, each robot's return right after."""
    sub = replace(
        instance,
        plies=(ply,),
        options=((opt,),),
        precedence=(),
        regions=(instance.region_of(ply),) if instance.regions else (),
        phase_conflicts=(),
        workspace_model=False,
        two_per_trip=False,
    )
    pick, place, returns = cycle_actions(sub, ply, opt.index, 0.0)
    return sub, Schedule("rig-envelope", (pick, place, *returns))


def _windows(opt: Option, robot: str, segments) -> dict[tuple[str, int], tuple[float, float]]:
    """Each phase segment's time range in the one-ply plan, as ``timed_phases`` splits a schedule."""
    pick_s, place_s = opt.pick_s, opt.place_s
    mid = pick_s + (place_s if opt.transport_s is None else min(place_s, opt.transport_s))
    end = pick_s + place_s
    spans = {
        "hold": (0.0, pick_s),
        "transport": (pick_s, mid),
        "drape": (mid, end),
        "return": (end, end + opt.return_of(robot)),
    }
    out = {}
    for phase, (a, b) in spans.items():
        n = segments(phase)
        for k in range(n):
            out[phase, k] = (a + (b - a) * k / n, a + (b - a) * (k + 1) / n)
    return out


def _aabb(poses, idx: np.ndarray | slice = slice(None)) -> tuple[np.ndarray, np.ndarray]:
    """(n, P, 3) lower and upper corners of each oriented box's axis-aligned box (m)."""
    c, ax, h = poses.centre[idx], poses.axes[idx], poses.half[idx]
    ext = np.einsum("npij,npj->npi", np.abs(ax), h)
    return c - ext, c + ext


def swept_boxes(bodies, ranges: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boxes (m) that hold every position of every rig box over the time ``ranges`` (held before the
    first key and after the last): lo, hi (M, 3) and the rig box of each (M,).

    Each key interval met is cut into sub-steps whose speed bound times half a sub-step is at most
    :data:`STEP_MM` for every box (:meth:`RobotBodies.speeds`: the motion is linear between keys);
    the boxes at the sub-steps' ends, grown by that, hold the box at every instant between them.
    Consecutive sub-steps are merged, per rig box, into pieces of at most :data:`CHUNK_MM` of motion."""
    from .clearance.bodies import poses_at

    times = bodies.traj.times
    last = len(times) - 1
    n_box = len(bodies.names)
    step_m = STEP_MM / 1000
    per_chunk = max(1, int(CHUNK_MM / (2 * STEP_MM)))
    los, his, body = [], [], []
    for t0, t1 in ranges:
        t0, t1 = max(t0, float(times[0])), min(t1, float(times[-1]))
        if t1 <= t0 or last == 0:  # a held state: the nearest key's boxes
            a, b = _aabb(poses_at(bodies, np.array([min(max(t0, times[0]), times[-1])])))
            los.append(a[0])
            his.append(b[0])
            body.append(np.arange(n_box))
            continue
        k0 = int(np.clip(np.searchsorted(times, t0, side="right") - 1, 0, last - 1))
        k1 = int(np.clip(np.searchsorted(times, t1, side="left"), 1, last))
        for k in range(k0, k1):
            lo_t, hi_t = max(float(times[k]), t0), min(float(times[k + 1]), t1)
            if hi_t <= lo_t:
                continue
            v = bodies.speeds_cached(k)  # (P,) m/s: any point of each box, over this key interval
            dt = hi_t - lo_t
            vmax = float(v.max())
            n = (
                MAX_SUBSTEPS
                if not math.isfinite(vmax)
                else int(np.clip(math.ceil(vmax * dt / (2 * step_m)), 1, MAX_SUBSTEPS))
            )
            a, b = _aabb(poses_at(bodies, np.linspace(lo_t, hi_t, n + 1)))
            grow = (v * dt / n / 2)[:, None]  # what a point moves off both ends' boxes within a sub-step
            for c0 in range(0, n, per_chunk):
                c1 = min(c0 + per_chunk, n)
                los.append(a[c0 : c1 + 1].min(axis=0) - grow)
                his.append(b[c0 : c1 + 1].max(axis=0) + grow)
                body.append(np.arange(n_box))
    return np.concatenate(los), np.concatenate(his), np.concatenate(body)


def _ranges(times: np.ndarray, a: float, b: float, waits: tuple[float, ...], widen: float):
    """The time ranges a phase segment ``a``..``b`` of the one-ply plan stands for in any plan: widened
    by ``widen`` (a frame), and the whole key intervals near an instant where a real plan may wait
    (``waits``: the pick's end, the place's end) that it meets (a wait stretches that interval: the
    robot passes the same poses more slowly)."""
    lo, hi = a - widen, b + widen
    out = [(lo, hi)]
    for w in waits:
        for k in range(len(times) - 1):
            t0, t1 = float(times[k]), float(times[k + 1])
            near_wait = t1 >= w - widen and t0 <= w + widen
            if near_wait and t1 >= lo and t0 <= hi:
                out.append((t0, t1))
    return out


def _compute(instance: Instance, ply: str, opt: Option, book: Path, cell: Path) -> dict[str, dict]:
    """Per robot of the option: its phase segments' part boxes (mm)."""
    from ..model.plan import build_plan
    from ..motion.layout import load_layout
    from ..motion.trajectory import trajectories
    from .clearance.bodies import GRIPPER, RobotBodies
    from .phases import segments

    sub, schedule = _one_ply_schedule(instance, ply, opt)
    plan_path = book.parent / f".rig-envelope-{ply}-{opt.index}.json"  # never written: paths resolve here
    plan = build_plan(sub, schedule, plan_path=plan_path, plybook_path=book, cell_path=cell)
    layout = load_layout(plan_path, cloth=False, plan=plan)
    sim = SimOptions()
    spf = sim.time_scale / sim.fps
    trajs = trajectories(layout, sim.fps, sim.time_scale, sim.settle_s)
    out: dict[str, dict] = {}
    widen = WIDEN_FRAMES * spf
    waits = (opt.pick_s, opt.pick_s + opt.place_s)
    for robot in opt.robots:
        bodies = RobotBodies.of(trajs[robot])
        gripper = np.array([k == GRIPPER for k in bodies.kind])
        per: dict[tuple[str, int], PartBoxes] = {}
        for (phase, k), (a, b) in _windows(opt, robot, segments).items():
            lo, hi, body = swept_boxes(bodies, _ranges(bodies.traj.times, a, b, waits, widen))
            lo, hi = lo * 1000, hi * 1000
            if phase in HELD and opt.payload_mm > 0:
                held = gripper[body][:, None]
                lo, hi = np.where(held, lo - opt.payload_mm, lo), np.where(held, hi + opt.payload_mm, hi)
            per[phase, k] = PartBoxes(bodies.names, lo, hi, body)
        out[robot] = per
    return out


def _stamp(path: Path) -> int:
    try:
        return os.stat(path).st_mtime_ns
    except OSError:
        return 0


def rig_envelopes(instance: Instance) -> dict[tuple, PartBoxes] | None:
    """Every (ply, option, robot, phase, segment)'s envelope from the rig's bodies; None without the
    rig's inputs. Options using every robot (a team in a two-robot cell) have no one to meet: skipped.
    Computed once per (ply, option) and inputs (:data:`_CACHE`)."""
    from .phases import Phase

    src = sources(instance)
    if src is None:
        return None
    book, cell = src
    stamp = (str(book.resolve()), str(cell.resolve()), _stamp(book), _stamp(cell))
    out: dict[tuple, PartBoxes] = {}
    for ply, opts in zip(instance.plies, instance.options, strict=True):
        for o in opts:
            if len(o.robots) >= len(instance.robots):
                continue
            key = (*stamp, ply, repr(o))
            hit = _CACHE.get(key)
            if hit is None:
                hit = _CACHE[key] = _compute(instance, ply, o, book, cell)
            for robot, per in hit.items():
                for (phase, k), boxes in per.items():
                    out[ply, o.index, robot, Phase(phase), k] = boxes
    return out
