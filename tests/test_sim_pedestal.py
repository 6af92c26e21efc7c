"""A drop low on a steep near flank, close to the rail: reached from the side, the arm clears the mould.

Hand-made cell: a robot on a rail along a half-cylinder mould (radius 1.6 m, like the half cone's wide
end), two pads on the flank facing it, 78° from the crown, 0.53 m above the floor. With the carriage
abreast of the drop the wrist sits over the robot's own pedestal, under the shoulder, and the arm folds
over its base into the mould (the 120-ply half cone's S023, S030, S073, ...: upper arm and forearm in
the tool). The analysis now stops the carriage short along the rail (core.analysis.arm); the same rig,
timeline and collision test as the motion check, sampled four times a frame, find the old motion in the tool
and the new one clear of it.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from plyteam.core.analysis import arm  # noqa: E402
from plyteam.core.inputs.cell import LinearAxis, Robot  # noqa: E402
from plyteam.core.model.plan import Plan  # noqa: E402
from plyteam.core.motion.kinematics import ArmGeometry  # noqa: E402
from plyteam.core.motion.layout import GripperLayout, Layout, RobotLayout, TableLayout  # noqa: E402
from plyteam.core.motion.timeline import robot_waypoints  # noqa: E402
from plyteam.plyteam_addon.sim import cell_scene, checks, rigs  # noqa: E402

pytestmark = pytest.mark.bpy

RADIUS, AXIS_Z, LEAN = 1.6, 0.2, np.radians(78.0)
CORE = Robot("R2", LinearAxis((-2000.0, 2200.0, 0.0), (1.0, 0.0, 0.0), 0.0, 14000.0, 500.0), 500.0, 2900.0,
             1000.0, 800.0, (), 300.0, 1500.0)  # fmt: skip
NORMAL = np.array([0.0, np.sin(LEAN), np.cos(LEAN)])
DROPS_MM = np.array(
    [[x, 1000 * RADIUS * NORMAL[1], 1000 * (AXIS_Z + RADIUS * NORMAL[2])] for x in (9300, 10400)]
)


def _mould() -> tuple[np.ndarray, np.ndarray]:
    """The half cylinder along X (m): its upper half, y from -R to R."""
    xs, angles = np.linspace(5.0, 13.0, 17), np.linspace(-np.pi / 2, np.pi / 2, 49)
    v = np.array([(x, RADIUS * np.sin(a), AXIS_Z + RADIUS * np.cos(a)) for x in xs for a in angles])
    n = len(angles)
    f = [
        (i * n + j, i * n + j + 1, (i + 1) * n + j + 1, (i + 1) * n + j)
        for i in range(len(xs) - 1)
        for j in range(n - 1)
    ]
    return v, np.array(f)


def _pose(g: str, xyz_mm, normal) -> dict:
    return {"gripper": g, "position_mm": list(map(float, xyz_mm)), "normal": list(map(float, normal)),
            "direction": [1.0, 0.0, 0.0]}  # fmt: skip


def _layout(carriage_mm: float) -> Layout:
    v, f = _mould()
    grips = [_pose(f"R2.G{k + 1}", (x, 0.0, 900.0), (0, 0, 1)) for k, x in enumerate((-2050.0, -950.0))]
    grips = [
        {**g, "uv_mm": [g["position_mm"][0], 0.0], "angle_deg": 0.0} for g in grips
    ]  # a grip's plan keys
    drops = [_pose(f"R2.G{k + 1}", p, NORMAL) for k, p in enumerate(DROPS_MM)]
    at = {"R2": {"from_mm": 500.0, "to_mm": carriage_mm}}
    back = {"R2": {"from_mm": carriage_mm, "to_mm": 500.0}}
    common = {"ply": "X", "option": 0, "robots": ["R2"], "grippers": ["R2.G1", "R2.G2"]}
    actions = [
        {**common, "kind": "pick", "start_s": 0.0, "end_s": 5.5, "grips": grips},
        {**common, "kind": "place", "start_s": 5.5, "end_s": 38.5, "axis": at, "drops": drops},
        {**common, "kind": "return", "start_s": 38.5, "end_s": 60.0, "axis": back},
    ]
    robot = RobotLayout(
        "R2", np.array([-2.0, 2.2, 0.0]), np.array([1.0, 0.0, 0.0]), 0.0, 14.0, 0.5, 1.0,
        np.array([0.0, -1.0, 0.0]), tuple(GripperLayout(f"R2.G{k}", "snake", 0.15, 0.6) for k in (1, 2)),
    )  # fmt: skip
    table = TableLayout(np.array([-1.7, 0.0, 0.9]), (3.4, 2.0), 0.9)
    plan = {"plies": ["X"], "actions": actions, "makespan_s": 60.0}
    plan |= {
        "schema": "plyteam.plan/2",
        "approach": "hand",
        "robots": ["R2"],
        "precedence": [],
        "planner": {},
    }
    return Layout("pedestal", Plan.from_json(plan), Path("pedestal.json"), v, f, table, (robot,), ())


def _arm_in_tool(carriage_mm: float) -> list[float]:
    """Process times (s) at which the rig's arm links overlap the mould, sampled as the motion check."""
    sampler, times = _sampled(carriage_mm)
    return [times[s] for s in sampler.collisions.get(("R2", "tool"), [])]


def _sampled(carriage_mm: float) -> tuple[checks.Sampler, list[float]]:
    """The motion check's sampler after the whole motion, and the process time (s) of each sample."""
    layout = _layout(carriage_mm)
    scene = cell_scene.clear_scene()
    names = cell_scene.build_cell(layout)
    fps, scale, substeps = 24, 20.0, 4
    robot = layout.robots[0]
    geom = ArmGeometry.for_reach(2.9, rigs.STACK_M)
    rig = rigs.build_rig(robot, bpy.data.collections[cell_scene.COLLECTION], geom, (0.8, 0.4, 0.1, 1))
    wps = robot_waypoints(layout, 1.0, scale / fps)["R2"]
    rigs.keyframe_rig(rig, robot, geom, wps, lambda t: 1 + int(round(t * fps / scale)))
    assert rig.max_ik_error_m < 1e-3  # the pads are where the plan puts them: the pose is reachable
    info = SimpleNamespace(rigs=[rig], cell=names)
    sampler, times = checks.Sampler(), []
    for frame in range(1, 1 + int(60.0 * fps / scale) + 1):
        for k in range(substeps):
            scene.frame_set(frame, subframe=k / substeps)
            times.append((frame - 1 + k / substeps) * scale / fps)
            sampler.sample_robots(info, len(times) - 1, bpy.context.evaluated_depsgraph_get())
    return sampler, times


def test_the_carriage_stops_short_of_a_low_near_flank_drop_and_the_arm_clears_the_mould():
    abreast = CORE.axis.position_of(float(DROPS_MM[:, 0].mean()))
    wrist = arm.wrist_centre(DROPS_MM, np.array([NORMAL, NORMAL]))
    # by hand: the wrist 0.665 m out along the normal from the pads, at y = 2.265 sin 78° = 2.215 m, on
    # the A1 axis (the rail at y = 2.2), at z = 0.533 + 0.665 cos 78° = 0.671 m: 0.33 m under the base top
    top = CORE.shoulder(abreast)
    assert abs(np.hypot(*(wrist[:2] - top[:2])) - abs(2200 - 1000 * (RADIUS + 0.665) * NORMAL[1])) < 1
    assert top[2] - wrist[2] == pytest.approx(1000 - 1000 * (AXIS_Z + (RADIUS + 0.665) * NORMAL[2]), abs=1)
    assert arm.under_shoulder(CORE, abreast, wrist)
    beside = arm.carriage_beside(CORE, abreast, wrist)
    assert beside and beside[0] < abreast  # short of the drop, towards the table
    assert not arm.under_shoulder(CORE, beside[0], wrist)
    old, new = _arm_in_tool(abreast), _arm_in_tool(beside[0])
    assert old, "abreast of the drop the folded arm should cross the mould"
    assert new == [], f"reached from the side, the arm still met the mould at {new[:5]} s"


def test_the_arm_folded_over_its_pedestal_is_reported_reaching_into_its_own_carriage():
    """Abreast of the drop the pads come down beside the robot's own carriage: the self check sees the
    pads and their mast inside the carriage's box (reported as self contacts, not yet a verdict)."""
    abreast = CORE.axis.position_of(float(DROPS_MM[:, 0].mean()))
    sampler, times = _sampled(abreast)
    hits = sampler.self_contacts.get("R2", [])
    assert len(hits) >= 20, hits
    parts = set().union(*(sampler.parts[(("R2", checks.SELF), k)] for k in hits))
    assert any(p.startswith("R2.G") and p.endswith("/R2_carriage") for p in parts), sorted(parts)[:8]
    # none at the table (the pick, 0-5.5 s); the pads are in the carriage while they press the drop
    at = [times[k] for k in hits]
    assert min(at) > 5.5 and any(25.0 <= t <= 38.5 for t in at)
    ranges = checks.self_contact_ranges(sampler, lambda k: round(times[k], 3), 1)
    assert ranges and {r.robot for r in ranges} == {"R2"}
