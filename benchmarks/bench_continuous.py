"""Benchmark of the continuous clearance check (``core.checks.clearance``): CPU time, peak memory and
instants evaluated on plans of growing length; writes the ``continuous`` section of docs/performance.md.

    .venv/bin/python benchmarks/bench_continuous.py [--before TREE] [--plies 40 120]

The plans: the sample's traditional plan and ``plyteam generate --tool plate --plies N --seed 4``'s
traditional plans (``--no-verify``; the check is what the verify loop, the simulation's verdict and the
export run on them). Each check runs in a child process of its own (its peak RSS is the check's), with
the tree as the package ``plyteam``: ``--before TREE`` (another checkout, e.g. ``git worktree add
/tmp/old REV``) is measured on the same plans, one after the other, and its report compared with this
tree's (equal but for ``evaluations``: what the speed-ups may change). ``BENCH_WRITE_DOCS=1`` writes the
section.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from _report import machine, update_section  # noqa: E402

CHILD = """
import json, resource, sys, time
from plyteam.core.checks.clearance import verdicts
from plyteam.core.motion.layout import load_layout
layout = load_layout(sys.argv[1], cloth=False)
t0 = time.process_time()
found = verdicts.plan_motion(layout).to_json()
cpu = time.process_time() - t0
print(json.dumps({"cpu_s": cpu, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "report": found}))
"""


def _plans(work: Path, plies: list[int]) -> list[tuple[str, int, Path]]:
    exe = Path(sys.executable).with_name("plyteam")
    books = [("sample (semicylinder)", 23, REPO / "samples" / "semicylinder" / "plybook.json")]
    for n in plies:
        out = work / f"plate{n}"
        subprocess.run(
            [exe, "generate", "--tool", "plate", "--plies", str(n), "--seed", "4", out],
            check=True,
            capture_output=True,
        )
        books.append(("plate, seed 4", n, out / "plybook.json"))
    plans = []
    for name, n, book in books:
        plan = work / f"{name.split()[0]}{n}.plan.json"
        subprocess.run(
            [exe, "plan", book, "--approach", "traditional", "--no-verify", "--out", plan],
            check=True,
            capture_output=True,
        )
        plans.append((name, n, plan))
    return plans


def _check(tree: Path, plan: Path, work: Path, limit_gb: float) -> dict:
    """One check in a child with ``tree`` as the package ``plyteam``, its address space capped at
    ``limit_gb`` (a check that needs more fails with a MemoryError: the row says so)."""
    import resource

    root = Path(tempfile.mkdtemp(dir=work))
    (root / "plyteam").symlink_to(tree.resolve(), target_is_directory=True)
    env = dict(os.environ, PYTHONPATH=str(root))
    cap = int(limit_gb * 2**30)

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    run = subprocess.run(
        [sys.executable, "-c", CHILD, str(plan)],
        capture_output=True,
        text=True,
        env=env,
        cwd=root,
        preexec_fn=limit,
    )
    if run.returncode == 0:
        return json.loads(run.stdout.strip().splitlines()[-1])
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    why = "out of memory" if "MemoryError" in run.stderr else run.stderr.strip().splitlines()[-1][:80]
    return {"failed": f"{why} at the {limit_gb:g} GB address-space cap after {cpu:.0f} s CPU"}


def _row(name: str, plies: int, makespan: float, label: str, got: dict, same: str) -> str:
    if "failed" in got:
        return f"| {name} | {plies} | {makespan:.0f} | {label} | {got['failed']} | | | | | |"
    rep = got["report"]
    robots = next((c for c in rep["clearance"] if c["between"] == ["R1", "R2"]), None)
    r12 = "-" if robots is None else f"{robots['min_mm']:.1f} / {robots['lower_bound_mm']:.1f}"
    flagged = len(rep.get("collisions", [])) + len(rep.get("self_contacts", []))
    return (
        f"| {name} | {plies} | {makespan:.0f} | {label} | {got['cpu_s']:.1f} | {got['rss_mb']:.0f} | "
        f"{rep['evaluations']} | {r12} | {flagged} | {same} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", type=Path, help="another checkout, measured on the same plans")
    ap.add_argument("--plies", type=int, nargs="*", default=[40, 120])
    ap.add_argument("--limit-gb", type=float, default=12.0, help="address-space cap of each check (GB)")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name, plies, plan in _plans(work, args.plies):
            makespan = json.loads(plan.read_text(encoding="utf-8"))["makespan_s"]
            now = _check(REPO, plan, work, args.limit_gb)
            if args.before is not None:
                old = _check(args.before, plan, work, args.limit_gb)
                same = ""
                if "report" in old and "report" in now:
                    a, b = (dict(g["report"], evaluations=0) for g in (old, now))
                    same = "yes" if a == b else "NO"
                rows.append(_row(name, plies, makespan, "before", old, ""))
                rows.append(_row(name, plies, makespan, "this tree", now, same))
                print(rows[-2], flush=True)
            else:
                rows.append(_row(name, plies, makespan, "this tree", now, ""))
            print(rows[-1], flush=True)
    table = "\n".join(
        [
            "| plan (traditional) | plies | makespan s | tree | CPU s | peak RSS MB | instants | R1–R2 min / bound mm "
            "| findings | report equal |",
            "|---|---|---|---|---|---|---|---|---|---|",
            *rows,
        ]
    )
    md = (
        "## Continuous check (`benchmarks/bench_continuous.py`)\n\n"
        f"{machine()}, load {load:.1f} at the start. `verdicts.plan_motion` (the check of the verify loop, "
        "the simulation's verdict and the export) of each plan, in a child process of its own: CPU s of the "
        "check alone, the child's peak RSS (the plan and layout included), the instants evaluated over all "
        "pairs, the robots' least clearance and its certified bound, findings (collisions + self contacts). "
        "`report equal`: the report of `--before` and of this tree equal but for the instants. Each check's "
        f"address space is capped at {args.limit_gb:g} GB.\n\n" + table
    )
    print(md)
    if os.environ.get("BENCH_WRITE_DOCS"):
        update_section("continuous", md)


if __name__ == "__main__":
    main()
