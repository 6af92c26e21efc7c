"""``plyteam simulate PLAN --jobs``: the simulation as per-ply bake jobs on Dask distributed (issue 22).

The job graph (:mod:`core.model.sim_jobs`) runs on a Dask cluster: a ``LocalCluster`` of ``--workers``
processes (default: the cores), or an existing one at ``--scheduler ADDRESS`` (``dask scheduler`` and
``dask worker`` by hand, a farm, dask-jobqueue/kubernetes). Dask schedules, retries and moves the data;
nothing here is a scheduler or a queue. Each job runs the Blender child (``plyteam.plyteam_addon.sim.batch``,
the bpy module in its own Python process, its own session, killed with the worker that started it):

* a bake job replays the caches of the plies under it (the upstream jobs' results: per-frame vertex
  arrays as ``.npz`` bytes, so no shared folder is needed for them) and returns its own;
* the checks job replays every cache, runs the checks and writes the heat-map and ``--blend``;
* a render job replays the caches of the plies it shows and renders its frame range (an AVI part);
  the parts are joined losslessly (``plyteam_addon.render.farm --join``).

The plan, its plybook and cell, and the output paths must be readable (writable) at the same path on
every worker (the same machine, or a shared folder). A failed job names its ply; the others' results are
kept and the run exits 1. Ctrl-C cancels every job: a LocalCluster is closed (its workers and their
Blender children die), on an existing cluster a Dask ``Event`` tells each running job to kill its child.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ...base import atomic, children
from ...base.errors import InputError, PlyteamError
from ...model import sim_jobs, sim_options
from ...model.report import (
    BakeJob,
    FailedPly,
    JobsRun,
    SimulationReport,
    simulation_from_json,
    write_report,
)

#: a job's retries after an error of its own (a killed worker is re-run by Dask without counting here)
RETRIES = 1
POLL_S = 0.5


def _batch(plan: str, extra: list[str], argv: list[str]) -> list[str]:
    # the workers render nothing in parallel themselves: one Blender process per job
    return [sys.executable, "-m", "plyteam.plyteam_addon.sim.batch", plan, *argv, "--workers", "1", *extra]


def _run_child(cmd: list[str], stop: str | None, what: str) -> str:
    """Run a Blender child to its end (stdout returned); killed when ``stop`` (a Dask Event) is set."""
    event = None
    if stop is not None:
        with contextlib.suppress(Exception):
            from distributed import Event

            event = Event(stop)
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(
            cmd,
            stdout=out,
            stderr=err,
            text=True,
            start_new_session=True,
            preexec_fn=children.die_with_parent,
        )
        try:
            while proc.poll() is None:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    proc.wait(POLL_S)
                if event is not None and proc.poll() is None and event.is_set():
                    raise PlyteamError(f"{what}: cancelled")
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    if proc.returncode != 0:
        msg = next((ln.split("error: ", 1)[1] for ln in stderr.splitlines() if "error: " in ln), None)
        tail = " | ".join(stderr.strip().splitlines()[-3:])
        why = msg or f"exit {proc.returncode}: {tail or 'no output'}"
        raise PlyteamError(f"{what} failed: {why}")
    return stdout


def _write_caches(folder: Path, results: tuple[dict, ...]) -> None:
    for r in results:
        (folder / f"{r['ply']}.npz").write_bytes(r["npz"])


def bake_task(plan: str, ply: str, argv: list[str], stop: str | None, *below: dict) -> dict:
    """A bake job on a worker: the caches under it in, its own cache out (bytes and timings)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="plyteam-bake-") as d:
        _write_caches(Path(d), below)
        replay = ",".join(r["ply"] for r in below)
        cmd = _batch(plan, ["--bake-ply", ply, "--cache-dir", d, "--replay", replay], argv)
        last = _run_child(cmd, stop, f"bake of ply {ply}").strip().splitlines()[-1]
        done = json.loads(last)
        npz = Path(done["cache"]).read_bytes()
    return {
        "ply": ply,
        "npz": npz,
        "timings": done["timings_s"],
        "wall_s": time.perf_counter() - t0,
        "pid": os.getpid(),
    }


def checks_task(
    plan: str, argv: list[str], outputs: list[str], stop: str | None, failed: tuple[str, ...], *bakes: dict
) -> dict:
    """The checks job: every baked ply replayed (the ``failed`` ones left out), the checks' report (and
    heat-map, .blend) out."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="plyteam-checks-") as d:
        _write_caches(Path(d), bakes)
        extra = ["--cache-dir", d, "--json", *outputs] + (
            ["--failed-plies", ",".join(failed)] if failed else []
        )
        cmd = _batch(plan, extra, argv)
        stdout = _run_child(cmd, stop, "checks")
    lines = stdout.splitlines()
    doc = json.loads(next(ln for ln in reversed(lines) if ln.startswith("{")))
    table = [ln for ln in lines if not ln.startswith(("{", "[")) and "| Saved" not in ln and "Fra:" not in ln]
    return {"doc": doc, "lines": table, "wall_s": time.perf_counter() - t0}


def render_task(plan: str, argv: list[str], frames: tuple[int, int], stop: str | None, *bakes: dict) -> dict:
    """A render job: the plies it shows replayed, frames ``a..b`` rendered to an AVI part (bytes)."""
    t0 = time.perf_counter()
    a, b = frames
    with tempfile.TemporaryDirectory(prefix="plyteam-render-") as d:
        _write_caches(Path(d), bakes)
        part = Path(d) / "part.avi"
        extra = [
            "--cache-dir",
            d,
            "--no-checks",
            "--frame-start",
            str(a),
            "--frame-end",
            str(b),
            "--out",
            str(part),
        ]
        _run_child(_batch(plan, extra, argv), stop, f"render of frames {a}-{b}")
        data = part.read_bytes()
    return {"frames": frames, "avi": data, "wall_s": time.perf_counter() - t0}


def plan_graph(
    plan: str, options: sim_options.SimOptions, render_parts: int
) -> tuple[sim_jobs.JobGraph, dict[str, sim_jobs.PlyWindow], sim_options.SimOptions]:
    """The job graph of a plan with these options (the plan read and checked here, before any job)."""
    from ...motion.layout import load_layout
    from ...motion.timeline import ply_events

    opts = options.effective()
    layout = load_layout(plan, opts.max_plies, opts.ply_resolution_mm, cloth=True)
    if not layout.plies:
        raise InputError(f"{plan}: the plan places no plies")
    events = ply_events(layout, opts.settle_s)
    end_t = max(float(layout.document.makespan_s), max(e.settle_until for e in events.values()))
    first = opts.frame_start or 1
    last = opts.frame_end or sim_jobs.frame_of(end_t, opts.fps, opts.time_scale) + 6
    windows = sim_jobs.windows_of(layout, opts.fps, opts.time_scale, opts.settle_s, last)
    touches = sim_jobs.close_pairs({p.id: p.target for p in layout.plies})
    touches |= {frozenset(p) for p in layout.document.precedence}
    graph = sim_jobs.job_graph(windows, touches, (first, last), render_parts)
    return graph, {w.ply: w for w in windows}, opts


def _client(workers: int | None, scheduler: str | None):
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise PlyteamError("--jobs needs dask and distributed: pip install dask distributed") from None
    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise PlyteamError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    n = workers or max(1, len(os.sched_getaffinity(0)))
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, memory_limit=0
    )
    return Client(cluster), cluster


@dataclass(frozen=True, eq=False)
class _Setup:
    """What every job is submitted with: the plan's graph, its estimates and the children's arguments."""

    plan: str  # resolved, the same path on every worker
    graph: sim_jobs.JobGraph
    est: dict[str, float]  # job id -> estimated seconds (for the jobs a run did not measure)
    workers: int
    argv: list[str]  # the Blender child's options
    outputs: list[str]  # the checks job's --heatmap / --blend


@dataclass(frozen=True, eq=False)
class _Outcome:
    """What the jobs returned: bake results by job id, failures by job id, the checks, the render parts."""

    results: dict[str, dict]
    failed: dict[str, str]
    checked: dict
    measured: dict[str, float]  # job id -> measured wall seconds
    parts: list[dict]
    wall_s: float


def _setup(args, out_print) -> _Setup:
    """The graph of the plan (read and checked before any job), its estimated critical path printed."""
    from ...model.sim_options import from_args

    options = from_args(args)
    plan = str(Path(args.plan).resolve())
    n = args.workers if args.workers is not None else max(1, len(os.sched_getaffinity(0)))
    graph, windows, opts = plan_graph(plan, options, n if args.out else 0)
    steps = math.ceil((opts.time_scale / opts.fps) / opts.step_s - 1e-9)
    render_per_frame = 0.3
    est = {j.id: sim_jobs.estimate_s(j, windows, steps, render_per_frame) for j in graph.jobs}
    est_path = sim_jobs.critical_path(graph, est)
    out_print(
        f"jobs: {len(graph.of_kind(sim_jobs.JobKind.BAKE))} bakes, "
        f"{len(graph.of_kind(sim_jobs.JobKind.RENDER))} render ranges, 1 checks; "
        f"critical path (estimated) {est_path.seconds:.0f} s: {' -> '.join(est_path.jobs)}"
    )
    argv = sim_options.child_argv(args)
    for d in args.allow_path:
        argv += ["--allow-path", str(Path(d).resolve())]
    outputs: list[str] = []
    if args.heatmap:
        outputs += ["--heatmap", str(Path(args.heatmap).resolve())]
    if args.blend:
        outputs += ["--blend", str(Path(args.blend).resolve())]
    return _Setup(plan, graph, est, n, argv, outputs)


def _submit(client, s: _Setup, stop: str, futures: dict[str, Any]) -> None:
    """Every bake and render job into ``futures`` (by job id), each after the jobs it depends on."""
    for j in s.graph.jobs:
        if j.kind is sim_jobs.JobKind.BAKE:
            task, first = bake_task, (s.plan, j.ply, s.argv, stop)
        elif j.kind is sim_jobs.JobKind.RENDER:
            task, first = render_task, (s.plan, s.argv, j.frames, stop)
        else:
            continue
        deps = [futures[d] for d in j.deps]
        futures[j.id] = client.submit(
            task, *first, *deps, key=f"{j.id}-{stop[-8:]}", retries=RETRIES, pure=False
        )


class _Progress:
    """The ``[ 12.5%] what`` lines the add-on's child reader shows as its progress."""

    def __init__(self, total: int, out_print) -> None:
        self.done, self.total, self.out_print = 0, total, out_print

    def __call__(self, what: str) -> None:
        self.done += 1
        self.out_print(f"[{100 * self.done / self.total:5.1f}%] {what}")


def _gather_bakes(
    s: _Setup, futures: dict[str, Any], progress: _Progress, out_print
) -> tuple[dict[str, dict], dict[str, str]]:
    """The bakes as they finish: results and failures by job id (a failure below fails those above)."""
    from distributed import as_completed

    results: dict[str, dict] = {}
    errors: dict[str, BaseException] = {}
    bake_futures = {futures[j.id]: j for j in s.graph.of_kind(sim_jobs.JobKind.BAKE)}
    for fut in as_completed(list(bake_futures)):
        j = bake_futures[fut]
        if fut.status == "finished":
            results[j.id] = r = fut.result()
            out_print(f"[job] bake {j.ply}: {r['timings']['bake_s']:.1f} s cloth, {r['wall_s']:.1f} s in all")
        else:
            errors[j.id] = fut.exception()
        progress(f"bake {j.ply} {'done' if j.id in results else 'FAILED'}")
    failed = _bake_failures(s.graph, errors)
    for k, v in failed.items():
        out_print(f"[job] FAILED {k}: {v}")
    return results, failed


def _run_checks(client, s: _Setup, stop: str, results: dict[str, dict], failed: dict[str, str]) -> dict:
    """The checks job over the baked plies (the failed ones named); its own failure ends the run."""
    bakes = s.graph.of_kind(sim_jobs.JobKind.BAKE)
    good = [results[j.id] for j in bakes if j.id in results]
    lost = tuple(j.ply or "" for j in bakes if j.id in failed)
    checks = client.submit(
        checks_task, s.plan, s.argv, s.outputs, stop, lost, *good, key=f"checks-{stop[-8:]}", pure=False
    )
    try:
        return checks.result()
    except Exception as exc:  # noqa: BLE001 - the checks job's own failure ends the run (exit 2)
        raise PlyteamError(f"checks job: {_why(exc)}") from None


def _gather_renders(
    s: _Setup, futures: dict[str, Any], failed: dict[str, str], measured: dict[str, float], progress
) -> list[dict]:
    """The render parts in the graph's order: a failed one named in ``failed``, a done one timed in ``measured``."""
    parts = []
    for j in s.graph.of_kind(sim_jobs.JobKind.RENDER):
        try:
            r = futures[j.id].result()
        except Exception as exc:  # noqa: BLE001 - a render after a failed bake, or its own failure
            failed.setdefault(j.id, _why(exc))
            continue
        measured[j.id] = r["wall_s"]
        parts.append(r)
        progress(f"render of frames {j.frames[0]}-{j.frames[1]} done")
    return parts


def _execute(s: _Setup, args, out_print) -> _Outcome:
    """The jobs on Dask, to their end; Ctrl-C (or any error) tells every running job to stop."""
    stop = f"plyteam-stop-{uuid.uuid4().hex}"
    client, cluster = _client(args.workers, args.scheduler)
    from distributed import Event

    event = Event(stop, client=client)
    futures: dict[str, Any] = {}
    t0 = time.perf_counter()
    try:
        _submit(client, s, stop, futures)
        progress = _Progress(len(s.graph.jobs), out_print)
        results, failed = _gather_bakes(s, futures, progress, out_print)
        checked = _run_checks(client, s, stop, results, failed)
        progress("checks done")
        for line in checked["lines"]:
            out_print(line)
        bakes = s.graph.of_kind(sim_jobs.JobKind.BAKE)
        measured = {j.id: results[j.id]["wall_s"] for j in bakes if j.id in results}
        measured["checks"] = checked["wall_s"]
        parts = _gather_renders(s, futures, failed, measured, progress)
        wall = time.perf_counter() - t0
    except KeyboardInterrupt:
        event.set()
        client.cancel(list(futures.values()), force=True)
        raise
    finally:
        if sys.exc_info()[0] is not None:
            with contextlib.suppress(Exception):
                event.set()
        client.close()
        if cluster is not None:
            cluster.close()
    return _Outcome(results, failed, checked, measured, parts, wall)


def _jobs_run(s: _Setup, o: _Outcome, args) -> tuple[JobsRun, sim_jobs.Path]:
    """The run's record: the measured critical path (estimates where a job was not measured), the
    projected makespans, every bake's timings or failure; and that critical path."""
    full = {j.id: o.measured.get(j.id, s.est[j.id]) for j in s.graph.jobs}
    path = sim_jobs.critical_path(s.graph, full)
    return JobsRun(
        workers=s.workers if not args.scheduler else None,
        scheduler=args.scheduler,
        wall_s=round(o.wall_s, 2),
        critical_path_s=round(path.seconds, 2),
        critical_path=tuple(path.jobs),
        critical_path_measured=all(j in o.measured for j in path.jobs),
        projected_s={str(w): round(sim_jobs.simulated_makespan(s.graph, full, w), 1) for w in (1, 2, 16, 64)},
        durations_s={k: round(v, 2) for k, v in o.measured.items()},
        bakes=tuple(
            BakeJob(
                j.ply or "",
                s.graph.bake_deps(j.ply or ""),
                j.frames,
                o.results[j.id]["timings"] if j.id in o.results else None,
                o.failed.get(j.id),
            )
            for j in s.graph.of_kind(sim_jobs.JobKind.BAKE)
        ),
        failed=dict(o.failed),
    ), path


def _report(s: _Setup, o: _Outcome, run_: JobsRun) -> SimulationReport:
    """The checks job's report with the failed bakes' plies flagged and the run's record."""
    rep = simulation_from_json(o.checked["doc"], "the checks job's report")
    bakes = s.graph.of_kind(sim_jobs.JobKind.BAKE)
    lost_plies = tuple(
        FailedPly(j.ply or "", f"bake job: {o.failed[j.id]}") for j in bakes if j.id in o.failed
    )
    return replace(
        rep,
        failed_plies=lost_plies,
        flagged=rep.flagged + tuple(f"ply {f.ply}: {f.reason}" for f in lost_plies),
        jobs=run_,
    )


def _write_outputs(o: _Outcome, rep: SimulationReport, args) -> SimulationReport:
    """The joined video (every part rendered, no job failed) and the report: both or neither."""
    report = args.report or (str(Path(args.out).with_name("simulation.json")) if args.out else None)
    with atomic.transaction():
        if args.out and o.parts and not o.failed:
            with atomic.atomic_path(args.out, suffix=".avi") as tmp:
                _join(sorted(o.parts, key=lambda r: r["frames"]), tmp)
            rep = replace(rep, video=str(Path(args.out).resolve()))
        if report:
            write_report(report, rep)
    return rep


def run(args, out_print=print) -> int:
    """``plyteam simulate --jobs``: the graph, the jobs on Dask, the report; the exit code."""
    s = _setup(args, out_print)
    o = _execute(s, args, out_print)
    run_, path = _jobs_run(s, o, args)
    rep = _write_outputs(o, _report(s, o, run_), args)
    out_print(
        f"critical path {path.seconds:.1f} s ({' -> '.join(path.jobs)}), wall {o.wall_s:.1f} s on "
        f"{run_.workers or args.scheduler} workers; projected "
        + ", ".join(f"{w} workers {t} s" for w, t in run_.projected_s.items())
    )
    for k, v in o.failed.items():
        out_print(f"FAILED: {k}: {v}")
    if o.failed:
        return 1
    return 0 if rep.ok else 1


def _why(exc: BaseException) -> str:
    """A job's error in one line (a child's own PlyteamError message, else the exception's type)."""
    return str(exc) if isinstance(exc, PlyteamError) else f"{type(exc).__name__}: {exc}"


def _bake_failures(graph: sim_jobs.JobGraph, errors: dict[str, BaseException]) -> dict[str, str]:
    """Each failed bake's reason, in the graph's order: its own error, or, when a ply under it failed
    (Dask passes the upstream error on), that it was not baked because of that ply."""
    failed: dict[str, str] = {}
    for j in graph.of_kind(sim_jobs.JobKind.BAKE):
        if j.id not in errors:
            continue
        below = [graph.job(d).ply for d in j.deps if d in failed]
        failed[j.id] = (
            f"not baked: the bake of ply {below[0]} under it failed" if below else _why(errors[j.id])
        )
    return failed


def _join(parts: list[dict], out: Path) -> None:
    """The render jobs' parts joined losslessly into ``out`` (the farm's remux, in a child Python)."""
    with tempfile.TemporaryDirectory(prefix=f".{out.name}.join-", dir=out.parent) as d:
        files = []
        for k, r in enumerate(parts):
            f = Path(d) / f"part_{k:04d}.avi"
            f.write_bytes(r["avi"])
            files.append(str(f))
        cmd = [sys.executable, "-m", "plyteam.plyteam_addon.render.farm", "--join", str(out), *files]
        proc = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=children.die_with_parent)
        if proc.returncode != 0:
            raise PlyteamError(f"joining the render parts failed: {proc.stderr.strip()[-300:]}")


__all__ = ["bake_task", "checks_task", "plan_graph", "render_task", "run"]
