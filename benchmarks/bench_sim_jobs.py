"""Job-split simulation against the monolithic one, side by side in one run (issue 22's targets).

    .venv/bin/python benchmarks/bench_sim_jobs.py [--plybook BOOK] [--workers 2] [--max-plies N]

Plans the book once (parallel approach, as ``make demo`` and bench_simulation), then simulates that plan
twice with the same options, one right after the other: ``plyteam simulate PLAN`` (the monolithic bake)
and ``plyteam simulate PLAN --jobs --workers N`` (a bake job per ply on a Dask LocalCluster, docs/
simulation.md). Each as a CLI child, its wall time and its CPU time (user + system of the command and all
its children) measured. Compares what the two laid: per ply the verdict and the RMS deviation (issue 22:
within 1 mm RMS, the same verdicts). The jobs run's critical path (measured, the time with unlimited
workers) is set against the monolithic run's bake. Writes the ``simulation-jobs`` section of
docs/performance.md.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="plyteam-bur-"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import machine, update_section  # noqa: E402
from plyteam.core.model.report import SimulationReport, load_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PLYTEAM = Path(sys.executable).with_name("plyteam")


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def simulate(plan: Path, out: Path, extra: list[str]) -> tuple[SimulationReport, float, float, int]:
    """One ``plyteam simulate`` run: its report, wall s, CPU s (the command and its children), exit code."""
    cmd = [str(PLYTEAM), "simulate", str(plan), "--report", str(out / "simulation.json")]
    cmd += ["--out", str(out / "video.avi"), *extra]
    out.mkdir(parents=True, exist_ok=True)
    cpu0, t0 = _children_cpu(), time.perf_counter()
    with open(out / "console.log", "w") as log:
        rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, check=False).returncode
    wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    if rc not in (0, 1):  # 1: a result (a flagged ply); anything else is a failed run
        raise SystemExit(f"{' '.join(cmd)} exited {rc}: see {out / 'console.log'}")
    report = load_report(out / "simulation.json")
    assert isinstance(report, SimulationReport), out
    return report, wall, cpu, rc


def compare(mono: SimulationReport, jobs: SimulationReport) -> tuple[list[str], float, int]:
    """Per-ply rows, the largest |ΔRMS| mm and the number of plies whose verdict differs."""
    by_ply = {p.ply: p for p in jobs.plies}
    rows, worst, differ = [], 0.0, 0
    for p in mono.plies:
        q = by_ply.get(p.ply)
        if q is None:
            rows.append(f"| {p.ply} | {p.deviation_rms_mm} | missing | {p.verdict.value} | missing |")
            differ += 1
            continue
        d = None
        if p.deviation_rms_mm is not None and q.deviation_rms_mm is not None:
            d = q.deviation_rms_mm - p.deviation_rms_mm
            worst = max(worst, abs(d))
        differ += p.verdict is not q.verdict
        rows.append(
            f"| {p.ply} | {p.deviation_rms_mm} | {q.deviation_rms_mm} | "
            f"{'' if d is None else f'{d:+.2f}'} | {p.verdict.value} | {q.verdict.value} |"
        )
    return rows, worst, differ


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plybook", type=Path, default=ROOT / "samples" / "semicylinder" / "plybook.json")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-plies", type=int, help="simulate only the first N plies (both runs)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "bench_sim_jobs")
    ap.add_argument("--no-write", action="store_true", help="print, do not touch docs/performance.md")
    args = ap.parse_args()

    from plyteam.core.planning.run import plan_plybook

    args.out.mkdir(parents=True, exist_ok=True)
    plan = args.out / "plan.json"
    load0 = os.getloadavg()[0]
    plan_plybook(args.plybook, None, approach="parallel", engine=None, time_limit_s=60.0, out=plan)
    extra = [] if args.max_plies is None else ["--max-plies", str(args.max_plies)]
    mono, mono_wall, mono_cpu, mono_rc = simulate(plan, args.out / "monolithic", extra)
    print(f"monolithic: {mono_wall:.0f} s wall, {mono_cpu:.0f} s CPU, exit {mono_rc}", flush=True)
    jobs, jobs_wall, jobs_cpu, jobs_rc = simulate(
        plan, args.out / "jobs", [*extra, "--jobs", "--workers", str(args.workers)]
    )
    print(f"jobs: {jobs_wall:.0f} s wall, {jobs_cpu:.0f} s CPU, exit {jobs_rc}", flush=True)
    rows, worst, differ = compare(mono, jobs)
    run = jobs.jobs
    assert run is not None, "the --jobs run wrote no jobs section"
    bake = float(mono.timings_s["bake_s"])
    ratio = jobs_wall / mono_wall
    path_ratio = run.critical_path_s / bake
    lines = [
        "## Job-split simulation against the monolithic one (`benchmarks/bench_sim_jobs.py`, issue 22)",
        "",
        f"{machine()}, 1-min load {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end. "
        f"`{args.plybook.relative_to(ROOT) if args.plybook.is_relative_to(ROOT) else args.plybook}`, "
        "parallel plan (ENHSP, 60 s), simulated twice one right after the other with the same options"
        f"{'' if args.max_plies is None else f' (first {args.max_plies} plies)'}: `plyteam simulate PLAN` and "
        f"`plyteam simulate PLAN --jobs --workers {args.workers}`. CPU = the command and all its children.",
        "",
        "| run | exit | wall s | CPU s | bake s | render s | critical path s | projected 2 / 16 / 64 workers s |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
        f"| monolithic | {mono_rc} | {mono_wall:.0f} | {mono_cpu:.0f} | {bake:.0f} | "
        f"{float(mono.timings_s['render_s']):.0f} | | |",
        f"| jobs, {args.workers} workers | {jobs_rc} | {jobs_wall:.0f} | {jobs_cpu:.0f} | | | "
        f"{run.critical_path_s:.0f}{'' if run.critical_path_measured else ' (estimated)'} | "
        + " / ".join(str(run.projected_s.get(w, "")) for w in ("2", "16", "64"))
        + " |",
        "",
        f"Targets: jobs wall ≤ 0.6 × the monolithic run's: **{ratio:.2f} ×** "
        f"({'met' if ratio <= 0.6 else 'NOT met'}); critical path ≤ 0.2 × the monolithic bake: "
        f"**{path_ratio:.2f} ×** ({'met' if path_ratio <= 0.2 else 'NOT met'}; "
        f"{' -> '.join(run.critical_path)}); per-ply RMS within 1 mm: largest |Δ| **{worst:.2f} mm** "
        f"({'met' if worst <= 1.0 else 'NOT met'}); verdicts differing: **{differ}**.",
        "",
        "| ply | RMS mm monolithic | RMS mm jobs | Δ mm | verdict monolithic | verdict jobs |",
        "|---|---:|---:|---:|---|---|",
        *rows,
    ]
    print("\n".join(lines))
    if not args.no_write:
        update_section("simulation-jobs", "\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
