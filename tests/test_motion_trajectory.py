"""The core's trajectory (core.motion.trajectory) is the Blender rig's motion: every box of both rigs,
evaluated by Blender at random subframes of a two-robot plan, sits where the trajectory's forward
kinematics puts it, within 1 mm (corner by corner)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from plyteam.core.model.sim_options import SimOptions  # noqa: E402
from plyteam.core.motion.trajectory import boxes_of, trajectories  # noqa: E402
from plyteam.plyteam_addon.sim import pipeline  # noqa: E402
from sim_plans import make_plan  # noqa: E402

pytestmark = pytest.mark.bpy


def _corners(lo, hi) -> np.ndarray:
    return np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def _blender_corners(name: str, depsgraph) -> np.ndarray:
    ob = bpy.data.objects[name].evaluated_get(depsgraph)
    co = np.array([v.co[:] for v in ob.data.vertices])
    m = np.array(ob.matrix_world)
    return co @ m[:3, :3].T + m[:3, 3]


def _hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    d = np.linalg.norm(a[:, None] - b[None], axis=2)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def test_trajectory_matches_the_evaluated_rig_within_a_millimetre(tmp_path):
    # two robots, each laying two plies with a pair of snakes, picking at the shared table in turn
    make_plan(tmp_path / "plan.json", ["P03", "P02", "P08", "P05"], ["R1", "R2"], parallel=True)
    opts = replace(SimOptions(), robots_only=True)
    info = pipeline.build_scene(tmp_path / "plan.json", opts)
    trajs = trajectories(info.layout, opts.fps, opts.time_scale, opts.settle_s)
    spf = opts.time_scale / opts.fps
    scene = bpy.data.scenes[info.scene]
    rng = np.random.default_rng(20)
    frames = rng.uniform(info.frame_start, info.frame_end, 40)
    worst = 0.0
    checked = 0
    for x in frames:
        f = int(np.floor(x))
        u = float(x - f)
        scene.frame_set(f, subframe=u)
        dg = bpy.context.evaluated_depsgraph_get()
        t = (f - 1 + u) * spf
        for traj in trajs.values():
            fr = traj.frames(t)
            for box in boxes_of(traj.robot, traj.geom):
                mine = (_corners(box.lo, box.hi) @ fr[box.name].T)[:, :3]
                err = _hausdorff(mine, _blender_corners(box.name, dg))
                assert err < 1e-3, f"{box.name} at {t:.3f} s: {1000 * err:.2f} mm off the rig"
                worst = max(worst, err)
                checked += 1
    assert checked > 40 * 2 * 20
    # the motion was not trivial: the carriage and the joints moved over the sampled instants
    for traj in trajs.values():
        assert np.ptp(traj.carriage) > 0.5 and np.ptp(traj.q, axis=0).max() > 0.5
