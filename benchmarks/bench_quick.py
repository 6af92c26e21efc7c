"""The quick path (issue 22): ``plyteam simulate --quick`` on the 23-ply sample, timed end to end.

A smoke test of the whole path (plan check, scene, rigs, cloth, checks, video) that must take at most
20 s on a quiet machine. The machine is shared, so the wall time is printed with the CPU time of the
command and all its children (``getrusage(RUSAGE_CHILDREN)``) and the load average around the run:
on a loaded machine the CPU time is the better measure of what the run costs. The plan is the sample's
traditional one (no planner time). The plan check, which ``--quick`` runs in the parent while the
Blender child starts (then the continuous check of the robots' motion, whose CPU the report gives),
is also timed on its own in this process (``verify_plan``: CPU and wall), so the table shows what the
overlap hides. Writes the "quick" section of docs/performance.md.

    .venv/bin/python benchmarks/bench_quick.py [--runs 3]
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

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import machine, update_section  # noqa: E402
from plyteam.core.model.report import SimulationReport, load_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "semicylinder" / "plybook.json"
PLYTEAM = Path(sys.executable).with_name("plyteam")
TARGET_S = 20.0


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def quick_run(plan: Path, out: Path) -> dict:
    """One ``plyteam simulate --quick --out``: wall, CPU (it and its children), load, the report's facts."""
    load0 = os.getloadavg()[0]
    cpu0, t0 = _cpu_children(), time.perf_counter()
    proc = subprocess.run(
        [str(PLYTEAM), "simulate", str(plan), "--quick", "--out", str(out / "video.avi")],
        capture_output=True,
        text=True,
    )
    wall, cpu = time.perf_counter() - t0, _cpu_children() - cpu0
    if proc.returncode not in (0, 1):
        raise SystemExit(f"plyteam simulate --quick failed (exit {proc.returncode}): {proc.stderr[-500:]}")
    return {"wall_s": wall, "cpu_s": cpu, "load": (load0 + os.getloadavg()[0]) / 2} | report_facts(
        out / "simulation.json", proc.stdout
    )


def report_facts(report: Path, stdout: str) -> dict:
    """What the benchmark keeps of a ``--quick`` run's report (the typed ``simulation.json``)."""
    doc = load_report(report)
    if not isinstance(doc, SimulationReport):
        raise SystemExit(f"{report}: a motion-check report, not the simulation's")
    return {
        "says_uncalibrated": "NOT the calibrated one" in stdout,
        "calibrated": doc.cloth_calibrated,
        "plies": doc.summary.plies,
        "frames": doc.frames[1] - doc.frames[0] + 1,
        "vertex_steps_M": doc.timings_s["cloth_vertex_steps_M"],
        "timings": dict(doc.timings_s),
    }


def check_alone(plan: Path) -> tuple[float, float]:
    """The parent's plan check of ``plyteam simulate PLAN --quick``, alone: (wall s, CPU s)."""
    from plyteam.core.cli.commands.simulate import add_arguments, verify_plan

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args([str(plan), "--quick"])
    t0, c0 = time.perf_counter(), time.process_time()
    verify_plan(args)
    return time.perf_counter() - t0, time.process_time() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="plyteam-bur-"))
    with tempfile.TemporaryDirectory(prefix="plyteam-quick-") as d:
        plan = Path(d) / "plan.json"
        subprocess.run(
            [str(PLYTEAM), "plan", str(SAMPLE), "--approach", "traditional", "--out", str(plan)],
            check=True,
            capture_output=True,
        )
        check_wall, check_cpu = check_alone(plan)
        print(f"plan check alone: {check_wall:.1f} s wall, {check_cpu:.1f} s CPU", flush=True)
        rows = []
        for k in range(args.runs):
            out = Path(d) / f"run{k}"
            out.mkdir()
            r = quick_run(plan, out)
            t = r["timings"]
            rows.append(
                f"| {k + 1} | {r['load']:.1f} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {t['build_s']:.1f} | "
                f"{t['bake_s']:.1f} | {t['render_s']:.1f} | {r['plies']} | {r['frames']} | "
                f"{r['vertex_steps_M']:.2f} | {t.get('continuous_check_cpu_s', float('nan')):.1f} "
                f"({t.get('continuous_check_in', 'child')}) | "
                f"{'yes' if r['says_uncalibrated'] and not r['calibrated'] else 'NO'} |"
            )
            print(rows[-1], flush=True)
    md = "\n".join(
        [
            "## Quick path (`benchmarks/bench_quick.py`: `plyteam simulate --quick` on the sample)",
            "",
            f"{machine()}. The sample's traditional plan; `--quick`: the first two plies, a coarse cloth "
            "(125 mm mesh, 100 ms steps, 1 s settling: not the calibrated one), 160×90 at 6 fps, 40×, "
            "rendered in the child; the plan check and then the continuous check of the robots' motion run "
            "in the parent while the child starts Blender, builds and bakes (the child merges the check after "
            "its render), the OpenGL probe in a thread of the child while it builds and bakes. "
            f"Target: ≤ {TARGET_S:.0f} s on a quiet machine; CPU = the command and "
            "all its children (user + system), the measure that does not depend on the other engineers' load. "
            f"The plan check alone (in the benchmark's process, before the runs): {check_wall:.1f} s wall, "
            f"{check_cpu:.1f} s CPU.",
            "",
            "| run | load | wall s | CPU s | build s | bake s | render s | plies | frames | vertex-steps M | "
            "continuous check CPU s (where) | says not calibrated |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
            *rows,
        ]
    )
    update_section("quick", md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
