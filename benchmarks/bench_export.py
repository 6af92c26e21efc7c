"""Benchmark of ``plyteam export``'s stages on a generated plan; writes the ``export`` section of
docs/performance.md.

    .venv/bin/python benchmarks/bench_export.py PLAN CELL

PLAN: e.g. ``plyteam generate --tool plate --plies 120 --seed 1 /tmp/g120`` planned with ``--approach
traditional --no-verify --no-workspace-model``; CELL: that cell with each robot's ``model`` and ``io``
from tests/data/kr210_cell/cell.json (the generated cell names no model). Each stage is timed in this
process, in the export's order; the KRL line budget is lifted so the later stages can be timed too.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from _report import machine, update_section  # noqa: E402


def main(plan: Path, cell_path: Path, keys: Path | None = None) -> None:
    import pickle

    from plyteam.core.execution import export, krl, outputs, parse, program, replay
    from plyteam.core.inputs.cell import load_cell
    from plyteam.core.model.plan import read_plan
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.core.motion.layout import load_layout
    from plyteam.core.motion.timeline import robot_waypoints
    from plyteam.core.motion.trajectory import Trajectory

    rows, load = [], os.getloadavg()[0]
    clock = time.perf_counter

    def timed(name, fn):
        t, c = clock(), time.process_time()
        out = fn()
        rows.append((name, clock() - t, time.process_time() - c))
        print(f"{name}: {rows[-1][1]:.1f} s wall, {rows[-1][2]:.2f} s CPU", flush=True)
        return out

    if keys is None:
        layout = timed("layout", lambda: load_layout(plan, cloth=False, cell_path=cell_path))
        wps = timed("waypoints", lambda: robot_waypoints(layout, SimOptions().settle_s, program.KEY_S))
        trajs = timed(
            "trajectories (core/motion rig keys at 0.1 s)",
            lambda: {r.id: Trajectory.of(r, wps[r.id], 1 / program.KEY_S, 1.0) for r in layout.robots},
        )
    else:
        with open(keys, "rb") as f:
            wps, trajs = pickle.load(f)
        rows.append(
            (
                "layout, waypoints, trajectories (core/motion: from --keys, not timed)",
                float("nan"),
                float("nan"),
            )
        )
    doc = read_plan(plan)
    cell = load_cell(cell_path)
    progs = timed("program build", lambda: program.build({r.id: r for r in cell.robots}, trajs, wps, "bench"))
    timed("limit verdicts", lambda: [v for p in progs.values() for v in program.limit_verdicts(p)])
    one = {r: len(krl.write_src(p, "b").splitlines()) for r, p in progs.items()}
    merged = timed("merge straight runs", lambda: {r: program.merged(p) for r, p in progs.items()})
    one_merged = {r: len(krl.write_src(p, "b").splitlines()) for r, p in merged.items()}
    progs = timed(
        "split into trips", lambda: {r: export.laid_out(p, doc, "b", "auto") for r, p in merged.items()}
    )
    texts = timed("KRL text", lambda: {r: krl.files(p, "b") for r, p in progs.items()})
    timed("KRL check", lambda: [krl.checked_files(t, progs[r]) for r, t in texts.items()])
    facts = []
    for r, p in progs.items():
        longest = max(len(t.splitlines()) for t in texts[r].values())
        facts.append(
            f"{r}: one .src {one[r]} lines unmerged, {one_merged[r]} merged ({len(merged[r].points)} points); "
            f"{len(p.parts)} modules, the longest file {longest} lines"
        )
        print(facts[-1], flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for t in texts.values():
            for name, text in t.items():
                (Path(tmp) / name).write_text(text)
        read = timed("read back", lambda: parse.read_programs(Path(tmp)))
        runs = timed("replay", lambda: replay.run(read))
        end = replay.makespan(runs)
        samples = timed("12 ms samples", lambda: {r: replay.trajectory(read[r], runs[r], end) for r in read})

        def csv():
            for r, (t, a) in samples.items():
                outputs.csv_text(
                    t, a, outputs.vacuum_states(t, runs[r].outputs, sorted(read[r].io.grippers)), None
                )

        timed("CSV", csv)
        timed(
            "rosbag",
            lambda: outputs.write_bag(
                Path(tmp) / "bag", {r: (*samples[r], runs[r].outputs) for r in read}, None
            ),
        )
    total = sum(s for _, s, _ in rows if s == s)
    cpu = sum(c for _, _, c in rows if c == c)
    body = "\n".join(f"| {n} | {s:.1f} | {c:.2f} |" for n, s, c in rows)
    print(f"total {total:.1f} s wall, {cpu:.2f} s CPU (timed stages), load {load:.1f}")
    if os.environ.get("BENCH_WRITE_DOCS"):
        update_section(
            "export",
            f"## Export (`benchmarks/bench_export.py`)\n\n{machine()}, load {load:.1f}. Plan {plan.name}: "
            f"makespan {end:.0f} s; {'; '.join(facts)} (budget {krl.LINE_BUDGET} a file).\n\n"
            f"| stage | wall s | CPU s |\n|---|---:|---:|\n{body}\n| total (timed) | {total:.1f} | {cpu:.2f} |\n",
        )


if __name__ == "__main__":
    args = sys.argv[1:]
    k = Path(args[args.index("--keys") + 1]) if "--keys" in args else None
    main(Path(args[0]), Path(args[1]), k)
