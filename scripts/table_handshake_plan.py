"""Re-make tests/data/kr210_cell/table_handshake.plan.json with the current code, its motion check the
continuous check's answer on the plan's own motion (not set by hand).

    .venv/bin/python scripts/table_handshake_plan.py

The plan: the traditional plan of tests/data/kr210_cell/plybook.json (``plyteam plan --approach
traditional --no-workspace-model --no-verify``), K1 (R1) and K4 (R2) kept, R2's actions moved to pick
``GAP_S`` after R1 reached its ``clear`` waypoint (the timeline's: K1 lifted clear of the shared table): a
handshake at the table
(tests/test_execution_export.py). ``checks.motion``: ``core.checks.clearance.check_plan`` on the result;
clean only with no collision and no self contact (a self contact is no timing's to separate: outcome
``unresolved``, the contacts named in ``reason``).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "kr210_cell"
OUT = DATA / "table_handshake.plan.json"
KEEP = {"K1": "R1", "K4": "R2"}
GAP_S = 0.5  # R2 picks this long after R1 cleared the table


def traditional(tmp: Path) -> dict:
    out = tmp / "five.plan.json"
    r = subprocess.run(
        [sys.executable, "-m", "plyteam.core", "plan", str(DATA / "plybook.json"), "--approach", "traditional",
         "--no-workspace-model", "--no-verify", "--out", str(out)],
        capture_output=True, text=True, cwd=ROOT.parent,
    )  # fmt: skip
    if r.returncode != 0:
        raise SystemExit(r.stderr.strip())
    return json.loads(out.read_text())


def r1_cleared_s(doc: dict) -> float:
    """When R1's timeline reaches its first ``clear`` waypoint in ``doc`` (K1 lifted clear of the table)."""
    from plyteam.core.motion.layout import load_layout
    from plyteam.core.motion.timeline import robot_waypoints

    path = DATA / ".table_handshake.tmp.plan.json"  # the plan's plybook and cell resolve beside it
    try:
        path.write_text(json.dumps(doc))
        wps = robot_waypoints(load_layout(path, cloth=False))["R1"]
    finally:
        path.unlink(missing_ok=True)
    return next(w.t for w in wps if w.label == "clear")


def two_plies(doc: dict) -> dict:
    acts = [dict(a) for a in doc["actions"] if a["ply"] in KEEP]
    if any(a["robots"] != [KEEP[a["ply"]]] for a in acts):
        raise SystemExit(f"the traditional plan no longer lays K1 by R1 and K4 by R2: {acts}")
    out = dict(doc)
    out.update(
        name="kr210-table-handshake",
        plybook="plybook.json",
        cell="cell.json",
        plies=list(KEEP),
        precedence=[p for p in doc["precedence"] if set(p) <= set(KEEP)],
        assignment={p: doc["assignment"][p] for p in KEEP},
        actions=acts,
    )
    k4_pick = next(a for a in acts if a["ply"] == "K4" and a["kind"] == "pick")
    shift = r1_cleared_s(out) + GAP_S - k4_pick["start_s"]
    for a in acts:
        if a["ply"] == "K4":
            a["start_s"] = round(a["start_s"] + shift, 6)
            a["end_s"] = round(a["end_s"] + shift, 6)
    acts.sort(key=lambda a: (a["start_s"], a["kind"] == "return"))
    out["makespan_s"] = max(a["end_s"] for a in acts)
    return out


def motion_check(doc: dict) -> dict:
    from plyteam.core.checks.clearance.check import check_plan

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "plan.json"
        body = doc | {"plybook": str(DATA / "plybook.json"), "cell": str(DATA / "cell.json")}
        path.write_text(json.dumps(body))
        report = check_plan(path)
    hits, selfs = report["collisions"], report["self_contacts"]
    if not hits and not selfs:
        return {"verified": True, "outcome": "clean", "collisions": 0}
    named = [
        f"{c['robot']} {' '.join(c['parts_seen'][:2])} at {c['time_s'][0]:.2f}-{c['time_s'][1]:.2f} s (self contact)"
        for c in selfs
    ] + [f"{' - '.join(c['between'])} at {c['time_s'][0]:.2f}-{c['time_s'][1]:.2f} s" for c in hits]
    return {
        "verified": False,
        "outcome": "unresolved",
        "collisions": len(hits),
        "reason": f"the continuous check (core.checks.clearance) finds {'; '.join(named)}: no timing separates it",
    }


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        doc = two_plies(traditional(Path(tmp)))
    motion = motion_check(doc)
    checks = dict(doc["checks"], motion=motion)
    if "safety" in checks:
        s = checks["safety"]
        not_verified = [x for x in s.get("not_verified", []) if not x.startswith("motion")]
        if not motion["verified"]:
            not_verified.append(f"motion check: {motion['reason']}")
        checks["safety"] = dict(
            s,
            motion=motion["verified"],
            verified=bool(motion["verified"] and s["workspace_model"]),
            not_verified=not_verified,
        )
    doc["checks"] = checks
    doc["comment"] = (
        "Made by scripts/table_handshake_plan.py: K1 by R1 and K4 by R2 from the traditional plan of this "
        "plybook (--no-workspace-model --no-verify), R2 picking 0.5 s after R1 lifted K1 clear of the shared table. "
        "checks.motion is the continuous check's answer on this plan's motion; the export needs --force "
        "(that, and the joint-limit verdicts: tests/test_execution_timing.py)."
    )
    OUT.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {OUT}: makespan {doc['makespan_s']:.2f} s, motion {motion}")


if __name__ == "__main__":
    main()
