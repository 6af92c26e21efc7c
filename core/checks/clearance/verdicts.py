"""The continuous check as the simulation's verdict: the clearance check of the motion the scene is
keyed with (:mod:`.check`), typed as the report's ``continuous`` block (``core.model.report``).

The full simulation and the Blender motion check sample BVH overlaps at frames; this proves clearance
between evaluations on the same boxes and the same motion, and adds what sampling cannot see: the
joint ranges and speeds of the rig's keys against the robot's arm model and the cell's safety distance
between the robots where the workspace model applies it. Every finding is a flagged line naming the
robot(s), the joint or the parts, and the time (:attr:`ContinuousCheck.flags`).
"""

from __future__ import annotations

from typing import Any

from ...model.report import ContinuousCheck
from ...model.sim_options import SimOptions
from ...motion.layout import Layout
from ...motion.trajectory import Trajectory
from .check import METHOD, check_layout, check_trajectories


def models(layout: Layout) -> dict[str, str | None]:
    """Each robot's arm model by name (None: the cell names none; its joints are not limit-checked)."""
    return {r.id: None if r.model is None else r.model.name for r in layout.robots}


def typed(found: dict[str, Any], layout: Layout) -> ContinuousCheck:
    """A clearance report (``check_layout`` / ``check_trajectories``) as the report's typed block."""
    return ContinuousCheck.from_json({"method": METHOD, **found, "models": models(layout)})


def plan_motion(
    layout: Layout, options: SimOptions | None = None, phases: dict | None = None
) -> ContinuousCheck:
    """The plan's motion keyed at the simulation's frames (``options``), as the scene's rigs are
    (``phases``: the layout's ``action_phases``, computed once by a caller that keys the motion again)."""
    return typed(check_layout(layout, options, phases=phases), layout)


def replayed_motion(layout: Layout, trajs: dict[str, Trajectory], end_s: float) -> ContinuousCheck:
    """A replay's motion (``plyteam simulate --program``): contacts and limits; the safety distance's
    windows are the plan's times, which a replay does not keep, so it is not applied (``safety`` empty)."""
    return typed(check_trajectories(layout, trajs, end_s, plan_timed=False), layout)
