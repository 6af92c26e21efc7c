"""Running LPG-td (the binary the ``up-lpg`` package ships) on the ENHSP models, metric included.

Unified Planning's LPG wrapper declares only the plan-length metric, while the models minimise the
``total_time`` fluent (the step makespan). LPG-td itself reads PDDL 2.1 metrics, so the model is written
with UP's PDDL writer, LPG runs on the files directly (``-n`` improving solutions within ``-cputime``),
and the last (best) plan file is mapped back to the model's actions by the writer's names. The plan then
goes through the same validator and decoding as ENHSP's. LPG is a local search: it proves neither
optimality nor unsolvability, so a run without a plan is a time-out or a fault, never a proof.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import tempfile
import time
from pathlib import Path

from ..base import children
from ..base.errors import PlanningError
from .enhsp_runner import Run
from .kinds import Status

#: LPG-td settings: two improving solutions (the first takes a fraction of a second on the sample,
#: the second ≈ 1 % better after ≈ 2 s), a fixed seed so a plan can be reproduced; ``-cputime`` is the limit
PARAMS = "-n 2 -seed 1"

_STEP = re.compile(r"^\s*[\d.]+:\s*\(\s*([^\s()]+)\s*\)")


def binary() -> Path:
    """The LPG-td executable of the installed ``up-lpg`` package, or a one-line reason why there is none."""
    spec = importlib.util.find_spec("up_lpg")
    if spec is None or spec.origin is None:
        raise PlanningError(
            "engine lpg needs the up-lpg package, which ships LPG-td only for Linux x86-64 and "
            "Python 3.7-3.12 (none for this Python): use the Python 3.11 lane "
            "(`bash scripts/setup_env.sh lts`, then .venv-lts/bin/plyteam) or engine enhsp"
        )
    exe = Path(spec.origin).parent / "lpg"
    if not exe.is_file() or not os.access(exe, os.X_OK):
        raise PlanningError(f"engine lpg: the up-lpg package has no executable LPG-td at {exe}")
    return exe


def available() -> bool:
    try:
        binary()
    except PlanningError:
        return False
    return True


def parse_plan(text: str, problem, item_named) -> object:
    """A ``SequentialPlan`` of ``problem`` from an LPG ``.SOL`` file (steps in time order; steps at one
    time are mutex-free in LPG's parallel plan, so the file's order is a valid sequence)."""
    from unified_planning.plans import ActionInstance, SequentialPlan

    actions = []
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith(";"):
            continue
        m = _STEP.match(line)
        if m is None:
            raise PlanningError(f"LPG wrote a plan line plyteam cannot read: {line.strip()[:120]!r}")
        try:
            action = item_named(m.group(1).lower())
        except Exception:  # UP raises its own exception types for unknown names
            action = None
        if action is None or not hasattr(action, "parameters"):
            raise PlanningError(f"LPG's plan names an action the model does not have: {m.group(1)!r}")
        actions.append(ActionInstance(action))
    return SequentialPlan(actions, problem.environment)


def _solutions(folder: Path) -> list[Path]:
    found = [
        (int(m.group(1)), p) for p in folder.glob("plan_*.SOL") if (m := re.search(r"_(\d+)\.SOL$", p.name))
    ]
    return [p for _, p in sorted(found)]


def run(problem, *, time_limit_s: float, what: str, params: str | None = None) -> Run:
    """Solve ``problem`` with LPG-td within ``time_limit_s``; ``plan`` is None only on a time-out."""
    from unified_planning.io import PDDLWriter

    exe = binary()
    params = params or PARAMS
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="plyteam-lpg-") as tmp:
        folder = Path(tmp)
        writer = PDDLWriter(problem)
        (folder / "domain.pddl").write_text(writer.get_domain())
        (folder / "problem.pddl").write_text(writer.get_problem())
        cpu = max(1, int(time_limit_s))
        cmd = [str(exe), "-o", "domain.pddl", "-f", "problem.pddl", "-out", "plan", "-cputime", str(cpu)]
        cmd += params.split()
        left = max(0.5, time_limit_s - (time.perf_counter() - t0))
        proc = subprocess.Popen(
            cmd,
            cwd=folder,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            errors="replace",
            preexec_fn=children.die_with_parent,
        )
        timed_out = False
        try:
            out, _ = proc.communicate(timeout=left + 2.0)  # LPG checks its CPU limit itself, now and then
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
            timed_out = True
        wall = time.perf_counter() - t0
        signal = children.killed_by(proc.returncode)
        plans = _solutions(folder)
        if signal and not timed_out and not plans:
            raise PlanningError(f"{what}: LPG was killed ({signal}) from outside plyteam before it finished")
        if not plans:
            if timed_out or re.search(r"[Cc][Pp][Uu].?time|search limit exceeded|time limit", out):
                return Run(None, Status.TIMEOUT, wall, f"-cputime {cpu} {params}", 0, out)
            last = next((ln.strip() for ln in reversed(out.splitlines()) if ln.strip()), "no output")
            raise PlanningError(f"{what}: LPG ended (exit {proc.returncode}) without a plan: {last[:200]}")
        plan = parse_plan(plans[-1].read_text(), problem, writer.get_item_named)
    wanted = int(m.group(1)) if (m := re.search(r"-n\s+(\d+)", params)) else 1
    status = Status.SATISFICING if len(plans) >= wanted and not timed_out else Status.TIMEOUT
    return Run(plan, status, wall, f"-cputime {cpu} {params}", len(plans), out)


__all__ = ["PARAMS", "available", "binary", "parse_plan", "run"]
