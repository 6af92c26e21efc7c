"""One plan request: what to plan, how, how safely and where to write it (issue 23).

``plyteam plan``, ``plyteam compare``, the add-on's operators and ``scripts/plan_and_simulate.py`` build a
:class:`PlanRequest` and hand it to :func:`core.planning.run.plan`; none of them carries its own copy of
the planner's parameters. Its defaults are the safe ones (issue 20): the arms' workspaces planned around
and the robots' motion checked. Opting out (``--no-workspace-model``, ``--no-verify``) is a field set to
False, and the plan then says it is not verified.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from ..base.errors import InputError
from .cpsat.search import DEFAULT_TARGET_GAP
from .kinds import ENGINES, Approach

#: re-plans of the closed loop with the motion check (core.planning.verify) unless told otherwise
DEFAULT_VERIFY_ITERATIONS = 6

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class PlanRequest:
    """Everything one planning run needs; the document it produces is the same whoever asks."""

    approach: str = Approach.PARALLEL
    engine: str | None = None
    time_limit_s: float = 60.0
    #: optimal: stop once the certified gap is this small (None: run to the limit or a proven optimum)
    target_gap: float | None = DEFAULT_TARGET_GAP
    #: plan around the arms' workspaces (core.checks.workspace); the check then enforces it
    workspace_model: bool = True
    #: the workspace model's arm: ``links`` (straight thickened links, the default) or ``rig`` (the rig's
    #: own bodies over each phase, core.checks.rig_envelopes: fewer re-plans, far more CPU)
    workspace_envelopes: str = "links"
    #: the closed loop with the motion check (core.planning.verify)
    verify: bool = True
    verify_iterations: int = DEFAULT_VERIFY_ITERATIONS
    #: which motion check the loop runs: ``continuous`` (core.checks.clearance in this process: no bpy,
    #: no gap between samples; the default) or ``blender`` (the rigs in a Blender child, sampled)
    motion_check: str = "continuous"
    #: how to start the motion check's child (the add-on passes Blender's own executable); empty: this
    #: Python with bpy as a module (core.planning.verify.batch_prefix)
    motion_prefix: tuple[str, ...] = ()
    two_per_trip: bool = False
    #: CP-SAT seconds for the shared lower bound (0: the relaxations only)
    bound_time_s: float = 0.0
    plybook_path: PathLike | None = None
    cell_path: PathLike | None = None
    #: the plan file to write (None: nothing written) and where relative paths point from without it
    out: PathLike | None = None
    plan_path: PathLike | None = None
    pddl_dir: PathLike | None = None
    gantt: PathLike | None = None

    def __post_init__(self) -> None:
        if self.approach not in ENGINES:
            raise InputError(f"unknown approach {self.approach!r}; choose one of {', '.join(ENGINES)}")
        engines = ENGINES[Approach(self.approach)]
        if self.engine is not None and self.engine not in engines:
            raise InputError(f"approach {self.approach} runs with {', '.join(engines)}, not {self.engine!r}")
        if self.verify_iterations < 0:
            raise InputError(f"--verify-iterations {self.verify_iterations}: must be 0 or more")
        if self.workspace_envelopes not in ("links", "rig"):
            raise InputError(f"--workspace-envelopes {self.workspace_envelopes!r}: choose links or rig")
        if self.motion_check not in ("blender", "continuous"):
            raise InputError(f"--motion-check {self.motion_check!r}: choose blender or continuous")


#: a request with both safety measures off: the library's keyword form (core.planning.run.plan_instance)
#: and the tests of planners, where the instance often has no geometry to check
UNCHECKED = {"workspace_model": False, "verify": False}
