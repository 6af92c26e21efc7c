"""Long fuzz run of every entry point (hypothesis); writes the `fuzz` section of docs/performance.md.

Run: ``.venv/bin/python benchmarks/bench_fuzz.py [--examples 600]`` (examples per entry point: plybook,
cell, plan, CLI options; 4 x 600 = 2,400 by default). Each example runs the real CLI in-process (see
tests/fuzz_inputs.py); the table counts outcomes, the wall time per example and the peak memory.
Target: 0 tracebacks, 0 multi-line messages, 0 half outputs, 0 runs over 30 s.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from _report import machine, update_section  # noqa: E402
from fuzz_inputs import (  # noqa: E402
    OPTION_VALUES,
    OPTIONS,
    OUTCOMES,
    base_plybook,
    cell_case,
    make_plan,
    mutations,
    options_case,
    plan_case,
    plybook_case,
)
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from plyteam.core.synthetic.books import cell_document  # noqa: E402


def fuzz(name: str, strategy, case, n: int, seed: int) -> tuple[Counter, float, list[str]]:
    counts: Counter = Counter()
    worst = 0.0
    defects: list[str] = []

    @settings(
        max_examples=n,
        deadline=None,
        database=None,
        derandomize=False,
        suppress_health_check=list(HealthCheck),
        phases=[__import__("hypothesis").Phase.generate],
    )
    @given(strategy)
    def one(args):
        nonlocal worst
        outcome, err, wall = case(args)
        counts[outcome] += 1
        worst = max(worst, wall)
        if outcome not in ("accepted", "refused") and len(defects) < 5:
            defects.append(f"{outcome}: {' '.join(err.split())[:200]}")

    __import__("hypothesis").seed(seed)(one)()
    return counts, worst, defects


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--examples", type=int, default=600, help="per entry point (default 600)")
    ap.add_argument("--seed", type=int, default=12)
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="plyteam-fuzz-"))
    plan_folder = work / "plan"
    plan = make_plan(plan_folder)
    entries = {
        "plybook": (mutations(base_plybook()), lambda ch: plybook_case(work / "b", ch)),
        "cell": (mutations(cell_document(4000.0)), lambda ch: cell_case(work / "b", ch)),
        "plan": (mutations(plan), lambda ch: plan_case(plan_folder, plan, ch)),
        "CLI options": (
            st.sampled_from(sorted(OPTIONS)).flatmap(
                lambda c: st.tuples(
                    st.just(c),
                    st.lists(st.tuples(st.sampled_from(OPTIONS[c]), OPTION_VALUES), min_size=1, max_size=3),
                )
            ),
            lambda a: options_case(work / "o", a[0], a[1]),
        ),
    }
    rows, notes, total = [], [], Counter()
    t0 = time.perf_counter()
    for name, (strategy, case) in entries.items():
        counts, worst, defects = fuzz(name, strategy, case, args.examples, args.seed)
        total.update(counts)
        rows.append(
            f"| {name} | {sum(counts.values())} | "
            + " | ".join(str(counts[o]) for o in OUTCOMES)
            + f" | {worst:.2f} |"
        )
        notes += [f"- {name}: {d}" for d in defects]
        print(rows[-1], flush=True)
    wall = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    head = "| entry point | examples | " + " | ".join(OUTCOMES) + " | slowest s |"
    md = [
        "## Fuzzing (`benchmarks/bench_fuzz.py`)",
        "",
        f"{machine()}; hypothesis, seed {args.seed}, {args.examples} examples per entry point, "
        f"{wall:.0f} s in all, peak memory of the fuzzing process {peak_mb:.0f} MB.",
        "Each example is a valid small plybook / cell / plan with 1-3 values replaced by hostile ones (NaN, "
        "infinities, huge integers, wrong types, control characters, deep nesting, escaping paths) or a "
        "command line with hostile option values, run through the real CLI in-process. `accepted`: exit 0/1 "
        "(for plans: every check passed, refused only by `--max-frames 1`, so Blender never starts); "
        "`refused`: exit 2 with one line and no output left. The other columns are defects.",
        "",
        head,
        "|" + "---|" * (len(OUTCOMES) + 3),
        *rows,
        f"| all | {sum(total.values())} | " + " | ".join(str(total[o]) for o in OUTCOMES) + " | |",
    ]
    if notes:
        md += ["", "Defects found:", *notes]
    update_section("fuzz", "\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
