"""Benchmark of issue 21's replay targets on real plans; writes the ``replay`` section of
docs/performance.md.

    nice -n 5 .venv/bin/python benchmarks/bench_replay.py WORK BOOK [BOOK ...]

BOOK: ``semicylinder``, ``dome`` (samples/) or ``g80`` (``plyteam generate --tool plate --plies 80
--seed 1``), optionally ``BOOK=ARG,ARG`` for options of ``plyteam plan`` other than the defaults. Each book is run as a user would for export, every step a ``plyteam`` command:

1. the cell: the book's, each robot naming ``"model": "KR 210 R2700-2"`` and an ``io`` map (gripper k
   of a robot on ``$OUT[k]``, progress on 101..116, as tests/data/kr210_cell/cell.json; the samples'
   cells name none and are not changed). Where the analysis then refuses plies (the real arm reaches
   less than the samples' nominal one), the cell ``plyteam analyze --suggest-cell --out-cell`` writes;
2. ``plyteam plan`` with the defaults (parallel, the workspace model, the continuous motion check);
3. ``plyteam export PLAN --out DIR --format krl`` (``--force`` where it refuses: said in the table);
4. ``plyteam simulate PLAN --program DIR`` at 100 % and with ``--override R1=50``.

Beside the commands' own figures, measured here from the written programs (``parse.read_programs``,
``replay.run``: the replayed segments, not the replay's flags):

- the largest joint deviation of the 100 % replay from the plan's motion (``core/motion``'s trajectory,
  the rig's keys every 0.1 s) at every 12 ms sample where the replay's clock is the plan's;
- whether every ordering of the plan between two robots is kept in the override's timing: for every two
  actions of different robots that follow one another in the plan (a dependency, a table turn, a pair
  the workspace model keeps apart), the first ends in the replay before the second starts; and on every
  team action no robot leaves a point before the other has reached it (the common carry).

A step's output already in WORK/BOOK is reused (its time as first measured, from WORK/BOOK/times.json):
run one book at a time. ``BENCH_WRITE_DOCS=1`` writes the section from every book found in WORK (and WORK/notes.md after it).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from _report import machine, update_section  # noqa: E402

PY = sys.executable
MODEL = "KR 210 R2700-2"
#: the replay's clock is the plan's where the two differ by less than this (s: the .src's 6-decimal
#: parts summed over a long program; the largest offset counted is reported)
SAME_CLOCK_S = 1e-3
#: an ordering is kept when the first event is at most this much after the second (s): the replay's
#: times are sums of the .src's 6-decimal parts
ORDER_TOL_S = 1e-3


def plyteam(args: list[str], log: Path) -> tuple[int, str, float]:
    t = time.perf_counter()
    r = subprocess.run([PY, "-m", "plyteam.core", *args], capture_output=True, text=True, cwd=REPO)
    wall = time.perf_counter() - t
    log.write_text(f"$ plyteam {' '.join(args)}\nexit {r.returncode}, {wall:.1f} s\n{r.stdout}\n{r.stderr}")
    print(f"plyteam {args[0]}: exit {r.returncode} in {wall:.1f} s", flush=True)
    return r.returncode, r.stdout + r.stderr, wall


def cell_for_export(src: Path, dst: Path) -> None:
    """The book's cell with each robot naming the real arm and an I/O map (what the export needs)."""
    cell = json.loads(src.read_text())
    ids = [r["id"] for r in cell["robots"]]
    for r in cell["robots"]:
        r["model"] = MODEL
        r.pop("reach_mm", None)  # a model robot's reach is its model's (a contradicting one is refused)
        r["io"] = {
            "grippers": {g["id"]: k + 1 for k, g in enumerate(r["grippers"])},
            "progress_out": [101, 116],
            "peer_progress_in": {p: [101, 116] for p in ids if p != r["id"]},
        }
    cell["name"] = f"{cell['name']} ({MODEL}, for export)"
    dst.write_text(json.dumps(cell, indent=2))


def book_of(name: str, work: Path) -> Path:
    if name in ("semicylinder", "dome"):
        return REPO / "samples" / name / "plybook.json"
    if name == "g80":
        out = work / "g80_book"
        if not (out / "plybook.json").exists():
            plyteam(
                ["generate", "--tool", "plate", "--plies", "80", "--seed", "1", str(out)], work / "gen.log"
            )
        return out / "plybook.json"
    raise SystemExit(f"unknown book {name!r}: semicylinder, dome or g80")


def run_book(name: str, work: Path, plan_args: list[str]) -> dict:
    d = work / name
    d.mkdir(parents=True, exist_ok=True)
    times_f = d / "times.json"
    times = json.loads(times_f.read_text()) if times_f.exists() else {}
    book = book_of(name, work)
    allow = ["--allow-path", str(work)]

    def step(key: str, done: Path, args: list[str]) -> tuple[int, str]:
        log = d / f"{key}.log"
        if done.exists() and log.exists() and key in times:
            text = log.read_text()
            return int(re.search(r"^exit (-?\d+)", text, re.M).group(1)), text
        code, out, wall = plyteam(args, log)
        times[key] = wall
        times_f.write_text(json.dumps(times, indent=1))
        return code, out

    cell = d / "cell.json"
    cell_for_export(book.parent / "cell.json", cell)
    code, out = step(
        "analyze",
        d / "analysis.json",
        ["analyze", str(book), "--cell", str(cell), "--quiet", "--out", str(d / "analysis.json"), *allow],
    )
    changes = []
    if code != 0:
        code, out = step(
            "suggest",
            d / "cell_suggested.json",
            [
                "analyze",
                str(book),
                "--cell",
                str(cell),
                "--suggest-cell",
                "--out-cell",
                str(d / "cell_suggested.json"),
                *allow,
            ],
        )
        changes = re.findall(r"^\s+(robots\[.*|table.*|[a-z_]+\.[a-z_]+: .*→.*)$", out, re.M)
        cell = d / "cell_suggested.json"
    plan = d / "plan.json"
    code, out = step(
        "plan", plan, ["plan", str(book), "--cell", str(cell), "--out", str(plan), *plan_args, *allow]
    )
    if code not in (0, 1) or not plan.exists():
        raise SystemExit(f"{name}: plyteam plan failed: {out.strip().splitlines()[-1]}")
    doc = json.loads(plan.read_text())
    progs = d / "programs"
    code, out = step(
        "export", progs / "PLY_R1.dat", ["export", str(plan), "--out", str(progs), "--format", "krl", *allow]
    )
    forced = None
    if code == 2:
        forced = out.strip().splitlines()[-1]
        code, out = step(
            "export_force",
            progs / "PLY_R1.dat",
            ["export", str(plan), "--out", str(progs), "--format", "krl", "--force", *allow],
        )
    if code != 0:
        raise SystemExit(f"{name}: plyteam export failed: {out.strip().splitlines()[-1]}")
    sims = {}
    for key, extra in (("sim100", []), ("sim50", ["--override", "R1=50"])):
        code, out = step(
            key, d / f"{key}.log", ["simulate", str(plan), "--program", str(progs), *extra, *allow]
        )
        sims[key] = {"exit": code, **parse_simulate(out)}
    measured = measure(plan, progs)
    return {
        "book": name,
        "plies": len(doc["plies"]),
        "cell_changes": changes,
        "plan": summary_of(doc),
        "plan_args": plan_args,
        "forced": forced,
        "times": times,
        "sims": sims,
        **measured,
    }


def summary_of(doc: dict) -> dict:
    m = (doc.get("checks") or {}).get("motion") or {}
    return {
        "makespan_s": doc["makespan_s"],
        "approach": doc.get("approach"),
        "engine": (doc.get("planner") or {}).get("engine"),
        "status": (doc.get("planner") or {}).get("status"),
        "motion": f"{'verified' if m.get('verified') else 'not verified'}, {m.get('outcome')}",
        "workspace_model": ((doc.get("checks") or {}).get("spatial_conflicts") or {}).get("workspace_model"),
    }


def parse_simulate(out: str) -> dict:
    got: dict = {"clearance": {}}
    if m := re.search(r"makespan ([\d.]+) s \(plan ([\d.]+) s, ([+-][\d.]+) %\)", out):
        got["makespan_s"], got["plan_s"], got["pct"] = float(m[1]), float(m[2]), float(m[3])
    if m := re.search(r"the plan's within ([\d.]+) deg", out):
        got["points_dev_deg"] = float(m[1])
    for m in re.finditer(r"^clear\s+(\S+ - \S+): min ([\d.]+) mm at ([\d.]+) s", out, re.M):
        got["clearance"][m[1]] = float(m[2])
    if m := re.search(r"^verdict (.*)$", out, re.M):
        got["verdict"] = m[1]
        got["collisions"] = int(m2[1]) if (m2 := re.search(r"(\d+) collision ranges", m[1])) else 0
        got["self_contacts"] = int(m2[1]) if (m2 := re.search(r"(\d+) self contacts", m[1])) else 0
    got["contacts"] = re.findall(r"^contact .*$", out, re.M)[:4]
    got["waits"] = re.findall(r"^waits\s+(.*)$", out, re.M)
    if "verdict" not in got:
        got["error"] = out.strip().splitlines()[-1] if out.strip() else "no output"
    return got


# -- the independent measures ------------------------------------------------------------------------


def plan_clock(prog, run) -> tuple[list, list, list]:
    """Per timed step of the program (moves and dwells, in order): (plan start, plan end), its replayed
    segment (t0, t1) and whether it moves. The plan's clock advances by each step's seconds from 0."""
    from plyteam.core.execution import program

    timed = [s for s in prog.steps if isinstance(s, program.Move | program.Dwell)]
    assert len(timed) == len(run.segments)
    spans, p = [], 0.0
    for s in timed:
        spans.append((p, p + s.seconds))
        p += s.seconds
    return spans, [(g.t0, g.t1) for g in run.segments], [isinstance(s, program.Move) for s in timed]


def leaves(spans, segs, moves, p: float) -> float:
    """When the replayed robot leaves the plan instant ``p``, taken early: the start of the step holding
    ``p`` (a dwell does not move the arm: then the start of the next move)."""
    import bisect

    k = max(bisect.bisect_right([a for a, _ in spans], p + 1e-6) - 1, 0)
    while k < len(segs) and not moves[k]:
        k += 1
    return segs[k][0] if k < len(segs) else segs[-1][1]


def reaches(spans, segs, moves, p: float) -> float:
    """When the replayed robot reaches the plan instant ``p``, taken late: the end of the step holding it."""
    import bisect

    k = bisect.bisect_left([b for _, b in spans], p - 1e-6)
    return segs[k][1] if k < len(segs) else segs[-1][1]


def measure(plan_path: Path, folder: Path) -> dict:
    import numpy as np
    from plyteam.core.execution import parse, program, replay
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.core.motion.layout import load_layout
    from plyteam.core.motion.timeline import robot_waypoints
    from plyteam.core.motion.trajectory import Trajectory

    doc = json.loads(plan_path.read_text())
    progs = parse.read_programs(folder)
    layout = load_layout(plan_path, cloth=False)
    wps = robot_waypoints(layout, SimOptions().settle_s, program.KEY_S)
    out: dict = {}
    # joints at 100 %: every 12 ms sample where the replay's clock is the plan's
    runs = replay.run(progs)
    dev_deg = dev_mm = offset = 0.0
    same = total = 0
    for r in layout.robots:
        tr = Trajectory.of(r, wps[r.id], 1.0 / program.KEY_S, 1.0)
        want = program.axes_of(tr)
        times, axes = replay.trajectory(progs[r.id], runs[r.id], replay.makespan(runs))
        spans, segs, _ = plan_clock(progs[r.id], runs[r.id])
        # the plan time the replay has reached at each sample (linear within a step)
        bt = np.array([0.0, *(x for s in segs for x in s)])
        bp = np.array([0.0, *(x for s in spans for x in s)])
        # after its last step the robot holds, both clocks run on
        bt, bp = np.append(bt, bt[-1] + 1e6), np.append(bp, bp[-1] + 1e6)
        plan_t = np.interp(times, bt, bp)
        ok = np.abs(plan_t - times) < SAME_CLOCK_S
        same += int(ok.sum())
        offset = max(offset, float(np.abs(plan_t - times)[ok].max()))
        total += len(times)
        t0 = tr.times[0]
        ref = np.column_stack([np.interp(times[ok] + t0, tr.times, want[:, j]) for j in range(7)])
        dev_deg = max(dev_deg, float(np.abs(ref[:, :6] - axes[ok, :6]).max()))
        dev_mm = max(dev_mm, float(np.abs(ref[:, 6] - axes[ok, 6]).max()))
    out["joints"] = {
        "dev_deg": dev_deg,
        "dev_e1_mm": dev_mm,
        "samples_same_clock": same,
        "samples": total,
        "clock_offset_s": offset,
    }
    # orderings at R1 = 50 %
    runs = replay.run(progs, {"R1": 0.5})
    clock = {rid: plan_clock(progs[rid], runs[rid]) for rid in progs}
    acts = [a for a in doc["actions"]]
    checked = broken = 0
    first_broken = None
    key = program.KEY_S

    def snap(t: float) -> float:
        return round(t / key) * key

    for a in acts:
        for b in acts:
            if a is b or snap(a["end_s"]) > snap(b["start_s"]):
                continue
            for ra in a["robots"]:
                for rb in b["robots"]:
                    if ra == rb:
                        continue
                    checked += 1
                    end_a = reaches(*clock[ra], snap(a["end_s"]))
                    start_b = leaves(*clock[rb], snap(b["start_s"]))
                    if end_a > start_b + ORDER_TOL_S:
                        broken += 1
                        first_broken = first_broken or (
                            f"{a['kind']} {a['ply']} by {ra} ends at {end_a:.2f} s, after {b['kind']} {b['ply']} "
                            f"by {rb} starts at {start_b:.2f} s (plan {a['end_s']:.2f} <= {b['start_s']:.2f})"
                        )
    rendezvous = late = 0
    drift = 0.0
    points = {rid: {round(x, 3) for x, _ in c[0]} for rid, c in clock.items()}  # each program point
    for a in acts:
        if len(a["robots"]) < 2:
            continue
        lo, hi = snap(a["start_s"]), snap(a["end_s"])
        for p in np.arange(lo, hi + key / 2, key):
            # between two points a team's robots are not synchronised (docs/execution.md): how far apart
            at = [
                float(np.interp(p, [x for s in clock[r][0] for x in s], [x for s in clock[r][1] for x in s]))
                for r in a["robots"]
            ]
            drift = max(drift, max(at) - min(at))
            if not all(round(p, 3) in points[r] for r in a["robots"]):
                continue  # the rendezvous is at the points both programs have
            arrive = max(reaches(*clock[r], p) for r in a["robots"])
            depart = min(leaves(*clock[r], p) for r in a["robots"])
            rendezvous += 1
            if arrive > depart + ORDER_TOL_S:
                late += 1
                first_broken = (
                    first_broken or f"team {a['kind']} {a['ply']}: a robot leaves plan {p:.1f} s early"
                )
    pairs = [
        (a, b)
        for a in acts
        for b in acts
        if a["ply"] in doc["plies"]
        and b["ply"] in doc["plies"]
        and a["kind"] == b["kind"] == "place"
        and [a["ply"], b["ply"]] in [list(x) for x in doc.get("precedence", [])]
    ]
    out["orderings"] = {
        "pairs_checked": checked,
        "broken": broken,
        "team_points": rendezvous,
        "team_points_broken": late,
        "team_drift_s": drift,
        "first_broken": first_broken,
        "dependencies": len(pairs),
        "makespan_s": replay.makespan(runs),
    }
    return out


# -- the section -------------------------------------------------------------------------------------


def section(results: list[dict], load: float) -> str:
    rows = []
    for r in results:
        s1, s5, j, o = r["sims"]["sim100"], r["sims"]["sim50"], r["joints"], r["orderings"]
        pl = r["plan"]

        def clear(s):
            return min(s["clearance"].values()) if s.get("clearance") else float("nan")

        rows.append(
            f"| {r['book']} ({r['plies']} plies) | {pl['makespan_s']:.2f} | {s1.get('makespan_s', float('nan')):.2f} "
            f"({s1.get('pct', float('nan')):+.2f} %) | {j['dev_deg']:.4f} ({j['samples_same_clock']}/{j['samples']}) "
            f"| {pl['motion']} / {s1.get('verdict', s1.get('error'))} | {s1.get('collisions', '-')} "
            f"| {s1.get('self_contacts', '-')} | {clear(s1):.1f} | {s5.get('makespan_s', float('nan')):.2f} "
            f"| {s5.get('collisions', '-')} ({s5.get('self_contacts', '-')} self) | {clear(s5):.1f} "
            f"| {o['broken']} of {o['pairs_checked']}; team points {o['team_points_broken']} of {o['team_points']} "
            f"(drift between points up to {o.get('team_drift_s', float('nan')):.2f} s) |"
        )
    notes = []
    for r in results:
        t = r["times"]
        steps = ", ".join(f"{k} {v:.0f} s" for k, v in t.items())
        notes.append(
            f"- **{r['book']}**: cell {'+ ' + '; '.join(r['cell_changes']) if r['cell_changes'] else 'as the book gives it'} "
            f"(+ {MODEL} and an io map); plan `plyteam plan {' '.join(r.get('plan_args') or ['(defaults)'])}`: "
            f"{pl_text(r['plan'])}; export "
            f"{'with --force: ' + r['forced'] if r['forced'] else 'without --force'}; wall: {steps}."
        )
    return (
        "## Replay of real plans (`benchmarks/bench_replay.py`)\n\n"
        f"{machine()}, load {load:.1f} (nice 5, one book at a time). Each book planned with the defaults "
        f"(`plyteam plan`: parallel, workspace model, continuous motion check) on its cell with {MODEL} "
        "and an io map, exported (`plyteam export --format krl`) and replayed (`plyteam simulate PLAN "
        "--program DIR`, core only) at 100 % and with `--override R1=50`. Joints: the 100 % replay against "
        "the plan's motion (the rig's keys every 0.1 s) at every 12 ms sample where the replay's clock is "
        "the plan's (count in brackets), max over A1..A6. Orderings at R1 50 %, measured from the replayed "
        "segments: for every two actions of different robots that follow one another in the plan "
        "(dependencies, table turns, workspace pairs), the first's end before the second's start; and at "
        "every point both programs of a team action have, no robot leaving before both arrived (between "
        "points the two drift apart: docs/execution.md; the largest drift in brackets).\n\n"
        "| book | plan makespan s | replay 100 % s | joints max dev deg | verdict plan / replay | collisions "
        "| self contacts | min R1-R2 clearance mm (100 %) | R1 50 %: makespan s | collisions | min clearance mm "
        "| orderings broken |\n|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---|\n"
        + "\n".join(rows)
        + "\n\n"
        + "\n".join(notes)
        + "\n"
    )


def pl_text(p: dict) -> str:
    return (
        f"{p['approach']}/{p['engine']} ({p['status']}), makespan {p['makespan_s']:.1f} s, motion {p['motion']}, "
        f"workspace model {p['workspace_model']}"
    )


def main(argv: list[str]) -> None:
    work, books = Path(argv[0]).resolve(), argv[1:]
    work.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()[0]
    for arg in books:
        name, _, extra = arg.partition("=")
        res = run_book(name, work, [a for a in extra.split(",") if a])
        before = work / name / "result.json"  # a re-run reuses the steps: keep the load they ran at
        res["load"] = max(load, json.loads(before.read_text())["load"]) if before.exists() else load
        (work / name / "result.json").write_text(json.dumps(res, indent=1, default=str))
        print(json.dumps({k: res[k] for k in ("sims", "joints", "orderings")}, indent=1, default=str))
    if os.environ.get("BENCH_WRITE_DOCS"):
        found = [json.loads(f.read_text()) for f in sorted(work.glob("*/result.json"))]
        order = {"semicylinder": 0, "dome": 1, "g80": 2}
        found.sort(key=lambda r: order.get(r["book"], 9))
        notes = work / "notes.md"  # what the figures mean, written by hand after a run
        extra = "\n" + notes.read_text() if notes.exists() else ""
        update_section("replay", section(found, max(r["load"] for r in found)) + extra)


if __name__ == "__main__":
    main(sys.argv[1:])
