"""Running ENHSP (a Java program) through Unified Planning, with every fault turned into a clear error.

UP starts ``java -jar enhsp.jar`` in its own session and sends SIGTERM on a time-out but does not
always wait for it; :func:`reap_java` kills and reaps whatever ENHSP process of ours is left, so no
Java process outlives the command. No Java, a crash, an unreadable or an invalid plan and a proven
unsolvable problem all raise :class:`~core.base.errors.PlanningError` with the cause.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import sys
import time
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from ..base import children
from ..base.errors import PlanningError
from .kinds import Approach, Engine, Status

#: ENHSP command-line settings per engine and approach, measured on the 23-ply sample and synthetic
#: plybooks (see docs/performance.md). The sequential ``simple`` model is a plateau of equivalent orders
#: where greedy best-first search on h_mrp is quick (h_add stalls beyond ~40 plies); the ``parallel``
#: model needs the cost-aware weighted A* on h_mrp to pick good combined steps (w = 1.5; the windowed
#: models of large plybooks need the greedier w = 5 to finish). enhsp-opt's settings (A* on the
#: admissible h_max) are fixed by up-enhsp.
PARAMS: dict[tuple[Engine, Approach], str | None] = {
    (Engine.ENHSP, Approach.SIMPLE): "-h hmrp -s gbfs",
    (Engine.ENHSP, Approach.PARALLEL): "-h hmrp -s WAStar -wh 1.5",
    (Engine.ENHSP_ANY, Approach.SIMPLE): "-h hmrp -s gbfs",
    (Engine.ENHSP_ANY, Approach.PARALLEL): "-h hmrp -s WAStar -wh 1.5",
    (Engine.ENHSP_OPT, Approach.SIMPLE): None,
    (Engine.ENHSP_OPT, Approach.PARALLEL): None,
}
ENGINES = (Engine.ENHSP, Engine.ENHSP_OPT, Engine.ENHSP_ANY)
LARGE_PARALLEL = "-h hmrp -s WAStar -wh 5"
#: the JVM's heap limit (``PLYTEAM_ENHSP_HEAP`` overrides it). Java's default is a quarter of the RAM and
#: the heap grows lazily towards it: ENHSP on a 30-ply window model of a 120-ply plate reached 1.38 GB
#: resident with the default, 0.47 GB with 700 MB of heap, the same plan in the same time
#: (docs/plan.md); the JVM says "OutOfMemoryError" (a one-line fault) if a model needs more.
HEAP = "768m"


def jvm_options() -> dict[str, str]:
    """``JDK_JAVA_OPTIONS`` for the ENHSP JVM: the heap limit first, the user's own options after it
    (the launcher takes the last -Xmx, so a user's setting wins)."""
    heap = os.environ.get("PLYTEAM_ENHSP_HEAP", HEAP)
    if not re.fullmatch(r"\d+[kKmMgG]?", heap):
        raise PlanningError(f"PLYTEAM_ENHSP_HEAP={heap!r}: expected a size such as 768m or 2g")
    user = os.environ.get("JDK_JAVA_OPTIONS", "")
    return {"JDK_JAVA_OPTIONS": f"-Xmx{heap} {user}".strip()}


@dataclass(frozen=True)
class Run:
    plan: object | None  # unified_planning.plans.SequentialPlan
    status: Status  # satisficing | optimal | anytime-complete | timeout
    wall_s: float
    params: str | None
    plans_found: int
    stdout: str


def warn(message: str) -> None:
    print(f"plyteam: {message}", file=sys.stderr)


def java_check() -> str:
    java = shutil.which("java")
    if java is None:
        raise PlanningError(
            "no Java runtime: ENHSP needs `java` (17 or newer) on PATH; install a JRE "
            "(e.g. apt-get install openjdk-17-jre-headless) or choose the optimal (CP-SAT) or "
            "traditional approach, which need no Java"
        )
    return java


def _children_running_enhsp() -> list[int]:
    me, found = os.getpid(), []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == me and b"enhsp" in (d / "cmdline").read_bytes():
                found.append(int(d.name))
        except (OSError, ValueError, IndexError):
            continue
    return found


def reap_java() -> int:
    """Kill (process group and all) and reap every ENHSP child of this process; returns how many."""
    if not Path("/proc").is_dir():
        return 0
    pids = _children_running_enhsp()
    for pid in pids:
        with contextlib.suppress(OSError):
            os.killpg(os.getpgid(pid), signal.SIGKILL)
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError, OSError):
            os.waitpid(pid, 0)
    return len(pids)


def _logs(result) -> tuple[str, str]:
    out, err = [], []
    for m in result.log_messages or []:
        (err if m.level.name == "ERROR" else out).append(m.message)
    return "".join(out), "".join(err)


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:  # the Java exception line says most
        if "Exception" in ln or "Error" in ln:
            return ln[:300]
    return lines[-1][:300] if lines else "no output"


def _engine(engine: str, params: str | None):
    from unified_planning.shortcuts import AnytimePlanner, OneshotPlanner, get_environment

    get_environment().credits_stream = None
    kwargs = {"params": {"params": params}} if params else {}
    factory = AnytimePlanner if engine == Engine.ENHSP_ANY else OneshotPlanner
    return factory(name=engine, **kwargs)


def run(
    problem,
    engine: str,
    *,
    approach: str = "parallel",
    time_limit_s: float,
    what: str,
    params: str | None = None,
) -> Run:
    """Solve ``problem`` with ``engine`` within ``time_limit_s``; ``plan`` is None only on a time-out.

    ``params`` overrides the ENHSP command-line settings of :data:`PARAMS` (not for enhsp-opt).
    """
    from unified_planning.engines import PlanGenerationResultStatus as S
    from unified_planning.engines import pddl_planner

    if engine not in ENGINES:
        raise ValueError(f"unknown ENHSP engine {engine!r}")
    params = params or PARAMS.get((engine, approach))
    java_check()
    t0 = time.perf_counter()
    plans_found = 0
    started: list = []
    try:
        with children.tied(pddl_planner, jvm_options()) as started, _engine(engine, params) as planner:
            if engine == Engine.ENHSP_ANY:
                result, best = None, None
                for res in planner.get_solutions(problem, timeout=time_limit_s):
                    result = res
                    if res.plan is not None:
                        best, plans_found = res.plan, plans_found + 1
                plan = best
            else:
                result = planner.solve(problem, timeout=time_limit_s)
                plan = result.plan
    except PlanningError:
        raise
    except Exception as exc:  # UP could not read what ENHSP wrote: garbage
        raise PlanningError(
            f"{what}: ENHSP returned output UP cannot read as a plan "
            f"({type(exc).__name__}: {str(exc).splitlines()[0][:200] if str(exc) else ''})"
        ) from None
    finally:
        reap_java()
    wall = time.perf_counter() - t0
    out, err = _logs(result) if result is not None else ("", "")
    status = result.status if result is not None else S.INTERNAL_ERROR
    signals = [children.killed_by(p.returncode) for p in started]
    timed_out = status == S.TIMEOUT or (engine == Engine.ENHSP_ANY and wall >= time_limit_s - 0.05)
    if plan is None and not timed_out and any(signals):
        raise PlanningError(
            f"{what}: ENHSP was killed ({next(filter(None, signals))}) from outside plyteam "
            "before it finished"
        )
    if timed_out:
        label = Status.TIMEOUT
    elif plan is None and (status == S.INTERNAL_ERROR or re.search(r"Exception|\bat [\w.$]+\(", err + out)):
        # ENHSP reports some crashes (a Java exception) with exit code 0 and no plan
        raise PlanningError(f"{what}: ENHSP crashed: {_last_line(err or out)}")
    elif (
        status in (S.UNSOLVABLE_PROVEN, S.UNSOLVABLE_INCOMPLETELY)
        and plan is None
        and not re.search(r"Problem unsolvable|Unsolvable Problem", out + err)
    ):
        # UP reads every exit without a plan as a proof; ENHSP says so itself only when it proved it
        raise PlanningError(
            f"{what}: ENHSP ended without a plan and without proving there is none: {_last_line(err or out)}"
        )
    elif status in (S.UNSOLVABLE_PROVEN, S.UNSOLVABLE_INCOMPLETELY) and plan is None:
        raise PlanningError(
            f"{what}: ENHSP proved there is no plan (check the gripper options, the robots "
            "of the cell and the dependency matrix)"
        )
    elif plan is None:
        raise PlanningError(
            f"{what}: ENHSP ended with status {status.name} and no plan: {_last_line(err or out)}"
        )
    elif engine == Engine.ENHSP_ANY:
        label = Status.ANYTIME_COMPLETE
    else:
        label = Status.OPTIMAL if status == S.SOLVED_OPTIMALLY else Status.SATISFICING
    if plan is not None and plans_found == 0:
        plans_found = 1
    return Run(
        plan, label, wall, params if engine != Engine.ENHSP_OPT else "-s WAStar -h hrmax", plans_found, out
    )


def expanded_nodes(stdout: str) -> int | None:
    found = re.findall(r"^Expanded Nodes:(\d+)", stdout, re.M)
    return int(found[-1]) if found else None


def validate(problem, plan, total_time, what: str) -> float:
    """UP's own sequential plan validator; returns the final ``total_time`` (the plan's makespan)."""
    from unified_planning.engines import ValidationResultStatus
    from unified_planning.shortcuts import PlanValidator

    with PlanValidator(name="sequential_plan_validator") as validator:
        res = validator.validate(problem, plan)
    if res.status != ValidationResultStatus.VALID:
        why = res.reason.name.lower().replace("_", " ") if res.reason else "invalid"
        bad = f" at {res.inapplicable_action}" if res.inapplicable_action is not None else ""
        raise PlanningError(f"{what}: the planner's plan failed UP's plan validator ({why}{bad})")
    value = next(iter((res.metric_evaluations or {}).values()), None)
    return float(Fraction(value)) if value is not None else float("nan")
