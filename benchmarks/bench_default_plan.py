"""Reliable time to target (issue 20, item 4): the sample's default plan, planned N times in a row;
writes the ``default-plan`` section of docs/performance.md.

Each run is the real command in a child process, ``plyteam plan samples/semicylinder/plybook.json
--approach optimal`` with today's defaults (the workspace model on), timed from start to exit. The
motion check (on by default too) is left out with ``--no-verify`` unless ``--with-verify``: its Blender
child takes minutes per plan on the shared machine and is not what the planner's time to target
measures. Reported: median and worst wall, makespan, × traditional, lower bound and gap per run.

    .venv/bin/python benchmarks/bench_default_plan.py [--runs 10] [--time-limit 60] [--with-verify]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from _report import machine, update_section  # noqa: E402

SAMPLE = REPO / "samples" / "semicylinder" / "plybook.json"


def one_run(where: Path, k: int, time_limit: float, verify: bool) -> dict:
    out = where / f"run{k}.plan.json"
    cmd = [sys.executable, "-m", "plyteam.core", "plan", str(SAMPLE), "--approach", "optimal"]
    cmd += ["--time-limit", str(time_limit), "--out", str(out)] + ([] if verify else ["--no-verify"])
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=where)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1):
        raise SystemExit(f"run {k} failed (exit {proc.returncode}): {proc.stderr.strip()}")
    doc = json.loads(out.read_text())
    pl = doc["planner"]
    return {
        "run": k,
        "wall_s": round(wall, 2),
        "planner_wall_s": pl["wall_s"],
        "makespan_s": doc["makespan_s"],
        "ratio": doc["baseline"]["ratio"],
        "lower_bound_s": pl["lower_bound_s"],
        "gap": pl["gap"],
        "status": pl["status"],
        "warm_start_makespan_s": pl.get("warm_start_makespan_s"),
        "workspace_model": doc["checks"]["spatial_conflicts"]["workspace_model"],
        "safety_verified": doc["checks"]["safety"]["verified"],
        "load": round(load, 1),
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--time-limit", type=float, default=60.0)
    p.add_argument("--with-verify", action="store_true", help="keep the default motion check on")
    args = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-default-") as tmp:
        for k in range(args.runs):
            rows.append(one_run(Path(tmp), k, args.time_limit, args.with_verify))
            r = rows[-1]
            print(
                f"run {k}: {r['wall_s']:.1f} s, makespan {r['makespan_s']:.2f} s, gap {r['gap'] * 100:.1f} %, "
                f"{r['status']}, load {r['load']}",
                flush=True,
            )
    walls = [r["wall_s"] for r in rows]
    gaps = [r["gap"] * 100 for r in rows]
    head = (
        "| run | wall s | planner s | makespan s | × traditional | lower bound s | gap % | status "
        "| warm start s | load |\n|---|---|---|---|---|---|---|---|---|---|"
    )
    body = "\n".join(
        f"| {r['run']} | {r['wall_s']:.1f} | {r['planner_wall_s']:.1f} | {r['makespan_s']:.2f} | {r['ratio']:.3f} "
        f"| {r['lower_bound_s']:.2f} | {r['gap'] * 100:.1f} | {r['status']} | {r['warm_start_makespan_s']} "
        f"| {r['load']} |"
        for r in rows
    )
    md = (
        "## Default plan of the sample: time to target over repeated runs\n\n"
        f"`benchmarks/bench_default_plan.py --runs {args.runs} --time-limit {args.time_limit:g}"
        f"{' --with-verify' if args.with_verify else ''}` ({machine()}, shared machine, load at each start "
        "in the table): `plyteam plan samples/semicylinder/plybook.json --approach optimal` with the "
        "workspace model on (the default)"
        + ("" if args.with_verify else "; the motion check off (`--no-verify`), timed separately")
        + ".\n\n"
        f"**Wall: median {statistics.median(walls):.1f} s, worst {max(walls):.1f} s; gap: median "
        f"{statistics.median(gaps):.1f} %, worst {max(gaps):.1f} %; makespan {min(r['makespan_s'] for r in rows):.2f}"
        f"–{max(r['makespan_s'] for r in rows):.2f} s.**\n\n{head}\n{body}\n"
    )
    update_section("default-plan", md)
    print(
        f"median {statistics.median(walls):.1f} s, worst {max(walls):.1f} s; written to docs/performance.md"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
