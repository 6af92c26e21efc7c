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
#: the held phases (the gripper boxes carry the ply's reach)
HELD = ("hold", "transport", "drape")


@dataclass(frozen=True, eq=False)
class PartBoxes:
    """One robot's envelope over one phase segment: an axis-aligned box per rig box (world mm)."""

    names: tuple[str, ...]
    lo: np.ndarray  # (P, 3)
    hi: np.ndarray

    @property
    def hull(self) -> Region:
        return Region(tuple(map(float, self.lo.min(axis=0))), tuple(map(float, self.hi.max(axis=0))))

    def distance(self, other: PartBoxes) -> tuple[float, str, str]:
        """The least distance between a box of this and a box of ``other`` (mm), with their names."""
        gap = np.maximum(
            0.0,
            np.maximum(self.lo[:, None], other.lo[None]) - np.minimum(self.hi[:, None], other.hi[None]),
        )
        d = np.sqrt((gap * gap).sum(axis=2))
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        return float(d[i, j]), self.names[i], other.names[j]


def sources(instance: Instance) -> tuple[Path, Path] | None:
    """The plybook and cell the instance came from, if it names both (the rig needs them)."""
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


def swept_boxes(bodies, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """(P, 3) lo and hi (m): a box per body holding every position it takes over the key intervals
    that meet ``t0``..``t1`` (the whole intervals; held before the first key and after the last)."""
    from .clearance.bodies import poses_at

    times = bodies.traj.times
    last = len(times) - 1
    k0 = int(np.clip(np.searchsorted(times, t0, side="right") - 1, 0, last))
    k1 = int(np.clip(np.searchsorted(times, t1, side="left"), 0, last))
    if k1 <= k0:  # within one key's hold (before the first, after the last)
        lo, hi = _aabb(poses_at(bodies, np.array([times[k0]])))
        return lo[0], hi[0]
    step_m = STEP_MM / 1000
    lo = np.full((len(bodies.names), 3), np.inf)
    hi = -lo
    for k in range(k0, k1):
        v = bodies.speeds_cached(k)  # (P,) m/s: any point of each box, over this key interval
        dt = float(times[k + 1] - times[k])
        vmax = float(v.max())
        n = (
            MAX_SUBSTEPS
            if not math.isfinite(vmax)
            else int(np.clip(math.ceil(vmax * dt / (2 * step_m)), 1, MAX_SUBSTEPS))
        )
        t = np.linspace(times[k], times[k + 1], n + 1)
        a, b = _aabb(poses_at(bodies, t))
        grow = (v * dt / n / 2)[:, None]  # what a point moves off both ends' boxes within a sub-step
        lo = np.minimum(lo, a.min(axis=0) - grow)
        hi = np.maximum(hi, b.max(axis=0) + grow)
    return lo, hi


def _compute(instance: Instance, ply: str, opt: Option, book: Path, cell: Path) -> dict[str, dict]:
    """Per robot of the option: its phase segments' part boxes (mm)."""
    from ..model.plan import build_plan
    from ..motion.layout import load_layout
    from ..motion.trajectory import trajectories
    from .clearance.bodies import GRIPPER, RobotBodies
    from .workspace import segments

    sub, schedule = _one_ply_schedule(instance, ply, opt)
    plan_path = book.parent / f".rig-envelope-{ply}-{opt.index}.json"  # never written: paths resolve here
    plan = build_plan(sub, schedule, plan_path=plan_path, plybook_path=book, cell_path=cell)
    layout = load_layout(plan_path, cloth=False, plan=plan)
    sim = SimOptions()
    spf = sim.time_scale / sim.fps
    trajs = trajectories(layout, sim.fps, sim.time_scale, sim.settle_s)
    out: dict[str, dict] = {}
    widen = WIDEN_FRAMES * spf
    for robot in opt.robots:
        bodies = RobotBodies.of(trajs[robot])
        gripper = np.array([k == GRIPPER for k in bodies.kind])
        per: dict[tuple[str, int], PartBoxes] = {}
        for (phase, k), (a, b) in _windows(opt, robot, segments).items():
            lo, hi = swept_boxes(bodies, a - widen, b + widen)
            lo, hi = lo * 1000, hi * 1000
            if phase in HELD and opt.payload_mm > 0:
                lo = np.where(gripper[:, None], lo - opt.payload_mm, lo)
                hi = np.where(gripper[:, None], hi + opt.payload_mm, hi)
            per[phase, k] = PartBoxes(bodies.names, lo, hi)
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
    from .workspace import Phase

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
