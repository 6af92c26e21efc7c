"""Whether a real arm follows a carried path in one configuration (no flip over the top mid-carry).

A six-axis arm whose path needs another configuration half way (shoulder front -> back, elbow up ->
down, wrist flip) swings A1/A3 or A4/A6 by up to half a turn between two instants of a motion it cannot
stop in: the timeline bends its lone carrier's lane only as far as the arm keeps its configuration
(:func:`core.motion.timeline.robot_waypoints`), and the rig never keys the flip (``core.motion.rig``).
"""

from __future__ import annotations

import contextlib

import numpy as np

from ..analysis import arm_model
from ..robot.kinematics import PoseRefused, kept_from, raw_many, reachable_many, solutions, solve
from .layout import RobotLayout

#: sampled poses per straight piece of a carried path (the rig keys every frame on it: a configuration
#: that holds at the waypoints but runs out between them is caught at these)
SAMPLES_PER_PIECE = 4


def _local_mm(robot: RobotLayout, carriage_m: float, contacts: dict[str, np.ndarray], turned: bool):
    """The flange pose (mm) in the robot's base frame holding ``contacts`` (world, m)."""
    mm = {}
    for g, f in contacts.items():
        m = np.array(f, float)
        m[:3, 3] *= 1000.0
        mm[g] = m
    flange = arm_model.flange_of(robot, mm, turned and len(mm) == 1)
    base = np.array(robot.base_matrix(carriage_m), float)
    base[:3, 3] *= 1000.0
    return np.linalg.inv(base) @ flange


def _locals_mm(
    robot: RobotLayout, path: list[tuple[float, dict[str, np.ndarray]]], turned: bool | np.ndarray
) -> np.ndarray:
    """(n, 4, 4) :func:`_local_mm` of every pose of ``path``: the flanges, the bases and their inverses
    in one call each where every pose holds the same pads (numpy's batched inverse and product are the
    4×4 ones, matrix by matrix, and :func:`arm_model.flanges_of` is :func:`arm_model.flange_of`
    elementwise: the same bits). ``turned``: one gripper's bar turned half a turn, or per pose the
    share of that turn."""
    bases = robot.base_matrices(np.array([c for c, _ in path], float))
    bases[:, :3, 3] *= 1000.0
    names = list(path[0][1]) if path else []
    if path and all(list(contacts) == names for _, contacts in path):
        pads = {g: np.array([contacts[g] for _, contacts in path], float).reshape(-1, 4, 4) for g in names}
        for m in pads.values():
            m[:, :3, 3] *= 1000.0
        flanges = arm_model.flanges_of(robot, pads, turned if len(pads) == 1 else False)
        return np.linalg.inv(bases) @ flanges
    shares = np.broadcast_to(np.asarray(turned, float), (len(path),))
    out = []
    for (_, contacts), share in zip(path, shares.tolist(), strict=True):
        mm = {}
        for g, f in contacts.items():
            m = np.array(f, float)
            m[:3, 3] *= 1000.0
            mm[g] = m
        out.append(arm_model.flange_of(robot, mm, share if len(mm) == 1 else False))
    return np.linalg.inv(bases) @ np.array(out)


def holds_one_configuration(robot: RobotLayout, path: list[tuple[float, dict[str, np.ndarray]]]) -> bool:
    """True if some configuration of the robot's model, started at the path's first pose, reaches every
    pose of ``path`` ((carriage m, contacts world m), in order) without changing, the bar turned or not
    (as the rig may turn it, once for the whole carry)."""
    model = robot.model
    if model is None or not path:
        return True
    for turned in (False, True):
        poses = _locals_mm(robot, path, turned)
        raw = raw_many(model, poses[1:])
        for start in solutions(model, poses[0]):
            if _holds_from(model, poses, raw, start.q):
                return True
    return False


def _holds_from(model, poses: np.ndarray, raw, start: np.ndarray) -> bool:
    """True if ``solve(..., keep_config=True)`` follows ``poses[1:]`` from ``start``."""
    return kept_from(model, poses, raw, start) is not None


def reachable_along(
    robot: RobotLayout, path: list[tuple[float, dict[str, np.ndarray]]], turned: bool
) -> np.ndarray:
    """(n,) whether the robot's model reaches each pose of ``path`` in some configuration, one
    gripper's bar turned half a turn or not (``kinematics.reachable_many``, one batch)."""
    assert robot.model is not None
    return reachable_many(robot.model, _locals_mm(robot, path, turned))


def joints_along(
    robot: RobotLayout, path: list[tuple[float, dict[str, np.ndarray]]], turn: np.ndarray | None = None
) -> np.ndarray:
    """(n, 7) joints A1..A6 (deg) and E1 (mm) of the robot's model along ``path`` ((carriage m,
    contacts world m)), in one configuration as the rig's IK holds it mid-carry: the first of the bar
    as it is or turned (``turn``: per pose the share of one gripper's half turn, as the carry turns
    it), and of the configurations at the first pose nearest :data:`arm_model.START_DEG`, that follows
    the whole path. Where none does, each pose is solved from the previous one (the configuration may
    change; the rig's error then shows it)."""
    model = robot.model
    assert model is not None
    carriage = np.array([1000.0 * c for c, _ in path])
    start_ref = np.array(arm_model.START_DEG)
    for turned in (False, True) if turn is None else (turn,):
        poses = _locals_mm(robot, path, turned)
        starts = sorted(solutions(model, poses[0]), key=lambda s: float(np.abs(s.q - start_ref).max()))
        raw = raw_many(model, poses[1:]) if starts else None
        for start in starts:
            qs = kept_from(model, poses, raw, start.q)
            if qs is not None:
                return np.column_stack([np.array(qs), carriage])
    poses = _locals_mm(robot, path, False if turn is None else turn)
    qs = []
    prev = arm_model.START_DEG
    for pose in poses:
        with contextlib.suppress(PoseRefused):
            prev = solve(model, pose, prev).q
        qs.append(np.asarray(prev, float))
    return np.column_stack([np.array(qs), carriage])
