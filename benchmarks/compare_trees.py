"""Bisect a planning regression between two checkouts: the instance each builds, then the ENHSP model.

Runs one child per tree with that tree as the package ``plyteam`` (a symlink on its own PYTHONPATH, this
venv's interpreter), so old layouts (flat ``core/``, before the stage packages) work too. Each child
builds the synthetic book of ``--plies`` (seed = plies, as bench_planning) or ``--book``, and prints
its instance (options with every duration, precedence, regions) and, per window of the parallel
approach, the ENHSP model's size and a hash of its actions (sorted, so the set order of PDDL constants
does not count). The parent prints what differs. ``--solve S`` also runs parallel/enhsp with limit S
in each tree, one after the other, and prints each window's expanded nodes and the CPU seconds.

    .venv/bin/python benchmarks/compare_trees.py /tmp/old [--plies 120] [--solve 400]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _jsonable(o):
    if dataclasses.is_dataclass(o):
        skip = {"meta", "grips", "drops", "gripper_robots"}  # paths; poses; derived from the cell
        return {f.name: _jsonable(getattr(o, f.name)) for f in dataclasses.fields(o) if f.name not in skip}
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, float):
        return round(o, 6)
    return getattr(o, "value", o)


def _child(args: argparse.Namespace) -> None:
    """In one tree: the instance, the windows' models and (``--solve``) the solve, as one JSON line."""
    from plyteam.core.planning import enhsp_models as em
    from plyteam.core.planning.run import load_instance

    try:
        from plyteam.core.synthetic.books import write_synthetic_plybook
    except ImportError:  # the flat layout before the stage packages
        from plyteam.core.synthetic import write_synthetic_plybook
    book = args.book or write_synthetic_plybook(args.plies, Path(tempfile.mkdtemp()) / "syn", seed=args.plies)
    inst, _, _ = load_instance(Path(book))
    models = []
    for sub in em.windows(inst, em.WINDOW_PLIES) if len(inst.plies) > em.WINDOW_PLIES else [inst]:
        model = em.build_model(sub, "parallel")
        with tempfile.TemporaryDirectory() as d:
            domain, _ = em.write_pddl(model, d)
            actions = sorted(Path(domain).read_text().split("(:action ")[1:])
        digest = hashlib.sha256("".join(actions).encode()).hexdigest()[:16]
        models.append({"plies": len(sub.plies), "actions": model.size, "sha": digest, "window": model.window})
    out = {"book_sha": hashlib.sha256(Path(book).read_bytes()).hexdigest()[:16], "models": models}
    out["instance"] = _jsonable(inst)
    if args.solve:
        t = time.process_time()
        s = em.solve(inst, approach="parallel", engine="enhsp", time_limit_s=args.solve)
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        out["solve"] = {
            "status": str(s.planner["status"]),
            "makespan_s": round(max(a.end_s for a in s.actions), 3),
            "python_cpu_s": round(time.process_time() - t, 1),
            "java_cpu_s": round(kids.ru_utime + kids.ru_stime, 1),
            "windows": [
                {k: str(v) if k == "status" else v for k, v in w.items()}
                for w in s.planner.get("windows", [])
            ],
        }
    print("RESULT " + json.dumps(out))


def _run(tree: Path, argv: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "plyteam").symlink_to(tree.resolve())
        env = {**os.environ, "PYTHONPATH": d}
        proc = subprocess.run(
            [sys.executable, __file__, "--child", *argv], env=env, capture_output=True, text=True, cwd=d
        )
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")), None)
    if line is None:
        sys.exit(f"{tree}: the child failed: {proc.stderr.strip().splitlines()[-1:]}")
    return json.loads(line[len("RESULT ") :])


def _differences(old: dict, new: dict) -> list[str]:
    out = [f"book {old['book_sha']} vs {new['book_sha']}"] if old["book_sha"] != new["book_sha"] else []
    a, b = old["instance"], new["instance"]
    out += [f"instance field {k} differs" for k in sorted(set(a) | set(b)) if k != "options" and a[k] != b[k]]
    for ply, xs, ys in zip(a["plies"], a["options"], b["options"], strict=True):
        if len(xs) != len(ys):
            out.append(f"{ply}: {len(xs)} options vs {len(ys)}")
            continue
        for x, y in zip(xs, ys, strict=True):
            d = {k: (x.get(k), y.get(k)) for k in sorted(set(x) | set(y)) if x.get(k) != y.get(k)}
            if d:
                out.append(f"{ply} option {x['index']}: {d}")
    for k, (x, y) in enumerate(zip(old["models"], new["models"], strict=False)):
        if x != y:
            out.append(f"window {k + 1} model: {x} vs {y}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", nargs="?", type=Path, help="the other checkout (e.g. a git worktree)")
    ap.add_argument("--plies", type=int, default=120)
    ap.add_argument("--book", help="a plybook instead of the synthetic one")
    ap.add_argument("--solve", type=float, default=0.0, help="also solve parallel/enhsp with this limit (s)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return _child(args)
    if args.old is None:
        ap.error("name the other checkout")
    book = [f"--book={Path(args.book).resolve()}"] if args.book else []  # the children run elsewhere
    argv = [f"--plies={args.plies}", f"--solve={args.solve}", *book]
    old, new = _run(args.old, argv), _run(REPO, argv)
    diffs = _differences(old, new)
    print("\n".join(diffs) if diffs else "instance and ENHSP models equal")
    for name, res in (("old", old), ("new", new)):
        print(name, "models", [(m["plies"], m["actions"]) for m in res["models"]])
        if "solve" in res:
            print(name, "solve", json.dumps(res["solve"]))


if __name__ == "__main__":
    main()
