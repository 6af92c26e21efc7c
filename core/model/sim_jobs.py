"""The simulation as a graph of jobs: one cloth bake per ply, the checks, and render frame ranges.

A ply's cloth lives only from the frame before its grip to its freeze frame (``core.motion.timeline``
``ply_events``), and it collides only with the table, the tool and the plies laid before it that it can
touch. The monolithic bake is already one-way: a ply is a collider of another only when it was
released before the other's contact, so the lower ply's motion never depends on the upper one. That
makes each ply's bake a job of its own, waiting only for the plies under it: their cached per-frame
vertices replay as collision meshes. Render jobs over frame ranges wait for the bakes of the plies
they show (every ply whose cloth window starts before the range ends: earlier than that the ply lies
flat on the table, as built). The checks wait for every bake.

Pure: windows, touches and durations in, jobs, critical path and simulated schedules out.
"""

from __future__ import annotations

import enum
import heapq
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..base.errors import InputError

#: solver cost of the calibrated cloth on the shared 2-core machine (docs/performance.md: 10-18 µs per
#: vertex-step); the estimate before a job is measured
US_PER_VERTEX_STEP = 12.0
#: fixed cost of a job's Blender process (start, read the plan, build the scene), seconds
JOB_OVERHEAD_S = 6.0
#: draped plies closer than this can touch (the analysis' stack gap, core.analysis.dependencies.GAP_MM)
TOUCH_MM = 10.0


class JobKind(enum.StrEnum):
    BAKE = "bake"
    CHECKS = "checks"
    RENDER = "render"


@dataclass(frozen=True)
class PlyWindow:
    """A ply's cloth in frames: simulated ``first..last`` (grip − 1 .. freeze), released at ``release``,
    its pads pressing it on at ``contact``."""

    ply: str
    first: int
    last: int
    contact: int
    release: int
    vertices: int = 0


@dataclass(frozen=True)
class Job:
    id: str
    kind: JobKind
    frames: tuple[int, int]
    deps: tuple[str, ...] = ()
    ply: str | None = None


@dataclass(frozen=True)
class JobGraph:
    jobs: tuple[Job, ...]  # in a topological order

    def job(self, job_id: str) -> Job:
        for j in self.jobs:
            if j.id == job_id:
                return j
        raise KeyError(job_id)

    def of_kind(self, kind: JobKind) -> tuple[Job, ...]:
        return tuple(j for j in self.jobs if j.kind is kind)

    def bake_deps(self, ply: str) -> tuple[str, ...]:
        """The plies whose caches the bake of ``ply`` replays."""
        return tuple(self.job(d).ply or "" for d in self.job(bake_id(ply)).deps)


def bake_id(ply: str) -> str:
    return f"bake:{ply}"


def close_pairs(targets: Mapping[str, np.ndarray], tolerance_mm: float = TOUCH_MM) -> set[frozenset[str]]:
    """Pairs of plies whose draped targets (world metres) come within ``tolerance_mm`` of each other:
    those that can touch. A KD-tree per ply, bounding boxes first (never all vertex pairs)."""
    from scipy.spatial import cKDTree

    tol = tolerance_mm / 1000.0
    ids = list(targets)
    boxes = {p: (targets[p].min(0) - tol, targets[p].max(0) + tol) for p in ids}
    trees: dict[str, cKDTree] = {}
    out: set[frozenset[str]] = set()
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            (alo, ahi), (blo, bhi) = boxes[a], boxes[b]
            if np.any(alo > bhi) or np.any(blo > ahi):
                continue
            tree = trees.setdefault(a, cKDTree(targets[a]))
            d, _ = tree.query(targets[b], distance_upper_bound=tol)
            if np.isfinite(d).any():
                out.add(frozenset((a, b)))
    return out


def frame_of(t: float, fps: int, time_scale: float) -> int:
    """The frame of process time ``t`` (s), as the scene keys it (``pipeline.SceneInfo.frame_of``)."""
    return 1 + int(round(t * fps / time_scale))


def windows_of(
    layout, fps: int, time_scale: float, settle_s: float, frame_end: int | None = None
) -> list[PlyWindow]:
    """Each ply's cloth window in frames, as ``plyteam_addon.sim.plies.build_ply`` sets its cache."""
    from ..motion.timeline import ply_events

    events = ply_events(layout, settle_s)
    out = []
    for ply in layout.plies:
        ev = events[ply.id]
        f = lambda t: frame_of(t, fps, time_scale)  # noqa: E731
        release = f(ev.release)
        last = max(release + 2, f(ev.settle_until))
        if frame_end is not None:
            last = min(last, max(frame_end, 2))
        out.append(PlyWindow(ply.id, max(1, f(ev.grip) - 1), last, f(ev.contact), release, len(ply.flat)))
    return out


def bake_jobs(windows: Sequence[PlyWindow], touches: Iterable[Iterable[str]]) -> list[Job]:
    """One bake per ply, waiting for each ply it can touch (``touches``: unordered pairs) that was
    released before its contact (a collider of it in the monolithic bake too)."""
    by = {w.ply: w for w in windows}
    if len(by) != len(windows):
        raise InputError("sim jobs: a ply appears twice in the windows")
    near: dict[str, set[str]] = {p: set() for p in by}
    for pair in touches:
        a, b = tuple(pair)
        if a in by and b in by:
            near[a].add(b)
            near[b].add(a)
    jobs = []
    for w in sorted(windows, key=lambda w: (w.release, w.ply)):
        under = sorted(
            (o for o in near[w.ply] if by[o].release <= w.contact), key=lambda o: (by[o].release, o)
        )
        jobs.append(Job(bake_id(w.ply), JobKind.BAKE, (w.first, w.last), tuple(map(bake_id, under)), w.ply))
    return jobs


def frame_ranges(first: int, last: int, parts: int) -> list[tuple[int, int]]:
    """``first..last`` in at most ``parts`` contiguous ranges of near-equal length, in order."""
    total = last - first + 1
    if total <= 0:
        raise InputError(f"frame range {first}..{last} is empty")
    n = max(1, min(parts, total))
    bounds = [first + (total * k) // n for k in range(n + 1)]
    return [(bounds[k], bounds[k + 1] - 1) for k in range(n)]


def job_graph(
    windows: Sequence[PlyWindow],
    touches: Iterable[Iterable[str]],
    frames: tuple[int, int],
    render_parts: int = 0,
) -> JobGraph:
    """Bakes, the checks (every bake) and ``render_parts`` render ranges of ``frames`` (the bakes of the
    plies whose cloth starts moving before the range ends)."""
    bakes = bake_jobs(windows, touches)
    jobs: list[Job] = list(bakes)
    jobs.append(Job("checks", JobKind.CHECKS, frames, tuple(j.id for j in bakes)))
    if render_parts:
        for a, b in frame_ranges(frames[0], frames[1], render_parts):
            shown = tuple(j.id for j in bakes if j.frames[0] <= b)
            jobs.append(Job(f"render:{a}-{b}", JobKind.RENDER, (a, b), shown))
    return JobGraph(tuple(jobs))


def estimate_s(
    job: Job, windows: Mapping[str, PlyWindow], steps_per_frame: int, render_s_per_frame: float
) -> float:
    """A job's expected duration before it is measured: the solver's vertex-steps for a bake, the
    frames for a render, the overhead of a Blender process for each."""
    a, b = job.frames
    if job.kind is JobKind.BAKE and job.ply is not None:
        w = windows[job.ply]
        return JOB_OVERHEAD_S + (b - a) * steps_per_frame * w.vertices * US_PER_VERTEX_STEP * 1e-6
    if job.kind is JobKind.RENDER:
        return JOB_OVERHEAD_S + (b - a + 1) * render_s_per_frame
    return JOB_OVERHEAD_S


@dataclass(frozen=True)
class Path:
    seconds: float
    jobs: tuple[str, ...]


def critical_path(graph: JobGraph, durations: Mapping[str, float]) -> Path:
    """The longest chain of dependent jobs by duration: the run's time with unlimited workers."""
    finish: dict[str, float] = {}
    via: dict[str, str | None] = {}
    for j in graph.jobs:  # topological
        start, prev = 0.0, None
        for d in j.deps:
            if finish[d] > start:
                start, prev = finish[d], d
        finish[j.id] = start + float(durations[j.id])
        via[j.id] = prev
    if not finish:
        return Path(0.0, ())
    end = max(finish, key=lambda k: finish[k])
    chain = [end]
    while via[chain[-1]] is not None:
        chain.append(via[chain[-1]])  # type: ignore[arg-type]
    return Path(finish[end], tuple(reversed(chain)))


def simulated_makespan(graph: JobGraph, durations: Mapping[str, float], workers: int) -> float:
    """The run's time on ``workers`` workers with these job durations: list scheduling in the graph's
    order, a free worker taking the first ready job (what Dask's scheduler does, without transfer
    costs). For projections from measured jobs to more workers."""
    if workers < 1:
        raise InputError(f"workers {workers}: must be at least 1")
    order = {j.id: k for k, j in enumerate(graph.jobs)}
    waiting = {j.id: set(j.deps) for j in graph.jobs}
    users: dict[str, list[str]] = {j.id: [] for j in graph.jobs}
    for j in graph.jobs:
        for d in j.deps:
            users[d].append(j.id)
    ready = [(order[k], k) for k, v in waiting.items() if not v]
    heapq.heapify(ready)
    running: list[tuple[float, str]] = []
    free, now = workers, 0.0
    while ready or running:
        while ready and free:
            _, k = heapq.heappop(ready)
            heapq.heappush(running, (now + float(durations[k]), k))
            free -= 1
        now, done = heapq.heappop(running)
        free += 1
        for u in users[done]:
            waiting[u].discard(done)
            if not waiting[u]:
                heapq.heappush(ready, (order[u], u))
    return now


__all__ = [
    "Job",
    "JobGraph",
    "JobKind",
    "Path",
    "PlyWindow",
    "bake_id",
    "bake_jobs",
    "close_pairs",
    "critical_path",
    "estimate_s",
    "frame_of",
    "frame_ranges",
    "job_graph",
    "simulated_makespan",
    "windows_of",
]
