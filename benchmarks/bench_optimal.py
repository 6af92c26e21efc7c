"""Benchmark of approach ``optimal`` (CP-SAT) against the issue's targets; writes the ``optimal`` section
of docs/performance.md.

* 23-ply sample: within 2 % of its proven lower bound in under 5 s wall, strictly shorter than the best
  ENHSP plan (parallel model, satisficing and anytime runs);
* synthetic plybooks of 40, 80 and 120 plies: a valid schedule within 60 s, certified gap < 5 %, peak
  memory < 2 GB;
* for each: ratio to the traditional baseline and to ENHSP's best plan.

Every optimal run goes through the whole pipeline (``plan_instance``: CP-SAT, the independent schedule
check, the spatial check, the plan document) in a fresh child process, whose peak RSS is the memory
figure. ENHSP runs in the parent (its JVM is a child process of its own).

    .venv/bin/python benchmarks/bench_optimal.py [--sizes 40,80,120] [--sample-limit 4] [--limit 60]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from _report import machine, update_section  # noqa: E402
from plyteam.core.errors import PlyteamError  # noqa: E402
from plyteam.core.planning.run import load_instance, plan_instance  # noqa: E402
from plyteam.core.synthetic import write_synthetic_plybook  # noqa: E402

SAMPLE = REPO / "samples" / "semicylinder" / "plybook.json"
ENHSP_RUNS = (("parallel", "enhsp"), ("parallel", "enhsp-any"))


def _optimal_child(instance, limit: float, queue) -> None:
    t0 = time.perf_counter()
    doc = plan_instance(instance, approach="optimal", time_limit_s=limit)
    wall = time.perf_counter() - t0
    pl = doc["planner"]
    queue.put({"makespan_s": doc["makespan_s"], "status": pl["status"], "wall_s": wall,
               "lower_bound_s": pl["lower_bound_s"], "gap": pl["gap"],
               "cpsat_bound_s": pl.get("bounds", {}).get("cpsat_s"), "ratio": doc["baseline"]["ratio"],
               "traditional_s": doc["baseline"]["makespan_s"], "warm_start": pl.get("warm_start"),
               "spatial_ok": doc["checks"]["spatial_conflicts"]["ok"],
               "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})


def run_optimal(instance, limit: float) -> dict:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_optimal_child, args=(instance, limit, queue))
    proc.start()
    try:
        result = queue.get(timeout=limit + 300)
    finally:
        proc.join(timeout=30)
    return result


def best_enhsp(instance, limit: float) -> tuple[float | None, str]:
    best, label = None, "no plan"
    for approach, engine in ENHSP_RUNS:
        try:
            doc = plan_instance(instance, approach=approach, engine=engine, time_limit_s=limit)
        except PlyteamError as exc:
            print(f"    {approach}/{engine}: failed: {exc}", flush=True)
            continue
        status = doc["planner"]["status"]
        print(f"    {approach}/{engine}: {status} {doc['makespan_s']:.1f} s", flush=True)
        if "fallback" in status:  # the traditional plan handed back, not an ENHSP plan
            continue
        if best is None or doc["makespan_s"] < best:
            best, label = doc["makespan_s"], f"{approach}/{engine} ({status})"
    return best, label


def bench(label: str, plybook: Path, limit: float, enhsp_limit: float) -> dict:
    instance, _, _ = load_instance(plybook)
    print(f"{label}: {len(instance.plies)} plies, optimal with {limit:g} s", flush=True)
    row = {"instance": label, "plies": len(instance.plies), "limit_s": limit}
    row.update(run_optimal(instance, limit))
    print(f"    optimal: {row['status']} {row['makespan_s']:.1f} s, bound {row['lower_bound_s']:.1f}, "
          f"gap {100 * row['gap']:.2f} %, wall {row['wall_s']:.1f} s, {row['peak_mb']:.0f} MB", flush=True)
    row["enhsp_s"], row["enhsp_run"] = best_enhsp(instance, enhsp_limit)
    return row


def fmt(v, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def markdown(rows: list[dict]) -> str:
    import os

    load = os.getloadavg()[0]
    lines = [
        "## Optimal approach (`benchmarks/bench_optimal.py`)", "",
        f"{machine()}, load average {load:.1f} when written (other runs sharing the cores slow CP-SAT "
        "down: its limits are wall-clock). `optimal` = CP-SAT interval model (docs/optimal.md), 2 workers, run through the full "
        "pipeline in a fresh process (peak RSS of that process; the analysis ran in the parent). Wall time "
        "= the whole `plan_instance` call (warm start, CP-SAT, checks, plan document). `bound` = the "
        "certified lower bound (max of the relaxations and CP-SAT's proven bound), `gap` = makespan / bound "
        "− 1. ENHSP best = the shorter of the parallel model's satisficing and anytime plans (a fallback to "
        "the traditional plan does not count).", "",
        "| instance | plies | limit s | status | wall s | makespan s | bound s | gap % | × trad. | × ENHSP best "
        "| ENHSP best s | peak MB | spatial ok |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        vs_enhsp = None if r["enhsp_s"] is None else r["makespan_s"] / r["enhsp_s"]
        lines.append(
            f"| {r['instance']} | {r['plies']} | {r['limit_s']:g} | {r['status']} | {r['wall_s']:.2f} "
            f"| {r['makespan_s']:.1f} | {r['lower_bound_s']:.1f} | {100 * r['gap']:.2f} | {r['ratio']:.3f} "
            f"| {fmt(vs_enhsp, '.3f')} | {fmt(r['enhsp_s'], '.1f')} | {r['peak_mb']:.0f} | {r['spatial_ok']} |")
    lines += ["", "Targets:"]
    for r in rows:
        if r["instance"] == "sample":
            shorter = r["enhsp_s"] is not None and r["makespan_s"] < r["enhsp_s"]
            ok = r["wall_s"] < 5 and r["gap"] < 0.02 and shorter
            lines.append(f"- sample: gap {100 * r['gap']:.2f} % (< 2 %), wall {r['wall_s']:.2f} s (< 5 s), "
                         f"{r['makespan_s']:.1f} s vs ENHSP best {fmt(r['enhsp_s'], '.1f')} s "
                         f"({r['enhsp_run']}) — {'met' if ok else 'NOT met'}.")
        else:
            ok = r["wall_s"] < 60 and r["gap"] < 0.05 and r["peak_mb"] < 2048
            lines.append(f"- {r['instance']}: gap {100 * r['gap']:.2f} % (< 5 %), wall {r['wall_s']:.1f} s "
                         f"(< 60 s), {r['peak_mb']:.0f} MB (< 2 GB) — {'met' if ok else 'NOT met'}.")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="40,80,120")
    ap.add_argument("--sample-limit", type=float, default=4.0, help="CP-SAT limit on the sample (s)")
    ap.add_argument("--limit", type=float, default=55.0, help="CP-SAT limit on the synthetic plybooks (s)")
    ap.add_argument("--enhsp-limit", type=float, default=60.0)
    args = ap.parse_args()
    rows = [bench("sample", SAMPLE, args.sample_limit, 20.0)]
    update_section("optimal", markdown(rows))
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(x) for x in args.sizes.split(",") if x):
            book = write_synthetic_plybook(n, Path(tmp) / f"syn{n}", seed=n)
            rows.append(bench(f"synthetic-{n}", book, args.limit, args.enhsp_limit))
            update_section("optimal", markdown(rows))
    print("wrote the optimal section of docs/performance.md")


if __name__ == "__main__":
    main()
