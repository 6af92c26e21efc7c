"""``plyteam simulate PLAN --program DIR [--override R1=50]`` in Blender (issue 21, item 4): the rigs are
keyed from the replayed programs, the plies grip and release at the programs' gripper outputs.

The plan (tests/data/kr210_cell/table_handshake.plan.json): K1 by R1, K4 by R2, which may only leave its
park once R1 has published its point 5 (its clear point, off the shared table; R2's park ends 0.5 s
after it). The expected joints and times are
worked out here from the files read back (``core.execution.parse``) by walking each program's steps:
a move is linear in joint space over its seconds / override, a dwell holds for its seconds, and a robot
that has not yet met a handshake wait has never been held up by one.

The frames are 0.1 s of process time (10 fps, time scale 1): the programs' own key (``program.KEY_S``),
so the plan's simulation keys the rig on the same instants the programs were exported from.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from plyteam.core.execution import parse  # noqa: E402
from plyteam.core.execution.program import Dwell, Move, Output, Program, Publish, WaitPeer  # noqa: E402
from plyteam.core.motion.kinematics import AXES, kuka_of_rig  # noqa: E402
from plyteam.core.motion.layout import load_layout  # noqa: E402
from plyteam.plyteam_addon.sim.keys import fcurves  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
PLAN = ROOT / "tests" / "data" / "kr210_cell" / "table_handshake.plan.json"
FPS, TIME_SCALE = 10, 1.0
SPF = TIME_SCALE / FPS  # process seconds per frame
#: the quick cloth (coarse mesh and steps, 1 s settling) at the programs' 0.1 s frames
OPTIONS = ("--fps", str(FPS), "--time-scale", str(TIME_SCALE), "--ply-resolution-mm", "125")
OPTIONS += ("--cloth-step-ms", "100", "--settle-s", "1")


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "plyteam.core", *args], capture_output=True, text=True, cwd=ROOT.parent
    )


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple[dict, Path, str]]:
    """The plan simulated as planned and from its exported programs at 100 % and with R1 at 50 %:
    per run its report, its baked .blend and its console."""
    out = tmp_path_factory.mktemp("replayrig")
    progs = out / "programs"
    r = _cli("export", str(PLAN), "--out", str(progs), "--format", "krl", "--force")  # joint-limit verdicts
    assert r.returncode == 0, r.stderr
    done = {}
    for name, extra in (
        ("plan", ()),
        ("replay", ("--program", str(progs))),
        ("half", ("--program", str(progs), "--override", "R1=50")),
    ):
        rep, blend = out / f"{name}.json", out / f"{name}.blend"
        r = _cli("simulate", str(PLAN), *OPTIONS, *extra, "--report", str(rep), "--blend", str(blend))
        assert r.returncode in (0, 1), r.stdout + r.stderr
        done[name] = (json.loads(rep.read_text()), blend, r.stdout)
    done["programs"] = parse.read_programs(progs)  # type: ignore[assignment]
    return done


def walk(prog: Program, override: float) -> tuple[np.ndarray, np.ndarray, dict, dict, float]:
    """By hand, up to the program's first handshake wait: breakpoints (times, A1..A6 + E1), the time of
    each published count and of each output, and when the first wait comes (inf: none)."""
    t, q = 0.0, np.asarray(prog.start, float)
    times, axes, published, outputs = [0.0], [q], {}, {}
    for s in prog.steps:
        if isinstance(s, WaitPeer):
            return np.array(times), np.array(axes), published, outputs, t
        if isinstance(s, Move):
            t += s.seconds / override
            q = np.asarray(prog.point(s.point).axes, float)
        elif isinstance(s, Dwell):
            t += s.seconds
        elif isinstance(s, Publish):
            published[s.count] = t
        elif isinstance(s, Output):
            outputs.setdefault((s.gripper, s.on), t)
        times.append(t)
        axes.append(q)
    return np.array(times), np.array(axes), published, outputs, math.inf


def rig_axes(robot: str, frame: float) -> np.ndarray:
    """A1..A6 (deg) and E1 (mm) of ``robot``'s rig at ``frame``, from its F-curves in the open file."""
    arm = bpy.data.objects[f"{robot}_rig"]
    curves = {(fc.data_path, fc.array_index): fc for fc in fcurves(arm)}
    rig_q = []
    for name, axis in zip(("A1", "A2", "A3", "A4", "A5", "A6"), AXES, strict=True):
        # the bone's rotation channel about the joint's axis (its local axis along the joint's world axis)
        m = np.array(arm.data.bones[name].matrix_local.to_3x3())
        local = m.T @ np.eye(3)["xyz".index(axis)]
        k = int(np.argmax(np.abs(local)))
        rig_q.append(np.sign(local[k]) * curves[(f'pose.bones["{name}"].rotation_euler', k)].evaluate(frame))
    loc = np.array([curves[("location", i)].evaluate(frame) for i in range(3)])
    rb = next(r for r in load_layout(PLAN, cloth=False).robots if r.id == robot)
    e1_m = float((loc - rb.base_matrices(np.zeros(1))[0][:3, 3]) @ rb.axis_dir)
    return np.append(kuka_of_rig(np.array(rig_q)), 1000.0 * e1_m)


def test_at_100_percent_the_rigs_move_as_the_programs_and_lay_the_plies_as_the_plan(runs):
    rep, blend, out = runs["replay"]
    plan_rep = runs["plan"][0]
    assert rep["replay"]["program"].endswith("programs")
    assert rep["replay"]["override_percent"] == {"R1": 100.0, "R2": 100.0}
    assert "replay of the programs in" in out and "replay" not in plan_rep
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    progs = runs["programs"]
    # R1 leads: until its first wait (after its clear point, 7.1 s) the program's plan seconds are the clock
    times, axes, _, _, first_wait = walk(progs["R1"], 1.0)
    assert first_wait > 6.0
    checked = 0
    for frame in range(1, int(first_wait / SPF), 7):
        t = (frame - 1) * SPF
        want = np.array([np.interp(t, times, axes[:, j]) for j in range(7)])
        got = rig_axes("R1", frame)
        assert np.abs(got[:6] - want[:6]).max() < 0.01, (frame, got, want)
        assert abs(got[6] - want[6]) < 0.01, (frame, got[6], want[6])
        checked += 1
    assert checked >= 9
    # R2 sits at its start until its first wait, as its program says
    times2, axes2, _, _, wait2 = walk(progs["R2"], 1.0)
    for frame in (1, int(wait2 / SPF) // 2):
        assert np.abs(rig_axes("R2", frame) - axes2[0]).max() < 0.01
    # every ply laid as in the plan's simulation: released onto the tool, none torn off, no collision.
    # (Not the RMS verdict: the quick cloth's K1 lands 7.7 or 16.4 mm RMS off, against 10 mm, from rigs
    # that move the same within 0.0001 deg: that cloth's deviations say nothing, docs/simulation.md)
    assert set(rep["plies"]) == set(plan_rep["plies"]) == {"K1", "K4"}
    for p, v in rep["plies"].items():
        assert v["breakaway"] is plan_rep["plies"][p]["breakaway"] is False, p
        assert v["deviation_rms_mm"] is not None and v["deviation_rms_mm"] < 50.0, (p, v)
    assert rep["summary"]["collisions"] == plan_rep["summary"]["collisions"] == 0
    # the replay's makespan is the plan's within 1 % (the plan's: 35.61 s)
    assert abs(rep["replay"]["makespan_s"] / rep["replay"]["plan_makespan_s"] - 1) < 0.01


def test_r1_at_half_speed_delays_r2_until_its_clear_point_and_the_plies_follow_the_outputs(runs):
    rep, blend, _ = runs["half"]
    full = runs["replay"][0]
    progs = runs["programs"]
    assert rep["replay"]["override_percent"] == {"R1": 50.0, "R2": 100.0}
    # R1's moves take twice their seconds (its vacuum dwell does not): by hand, to its clear point
    _, _, published, outputs, _ = walk(progs["R1"], 0.5)
    _, _, full_published, _, _ = walk(progs["R1"], 1.0)
    # R2 parks through waits for R1's points 1..5 (each after a dwell) and then a 0.4 s dwell: its first
    # move comes after R1's clear point 5 plus that dwell
    steps = progs["R2"].steps
    first_move = next(i for i, s in enumerate(steps) if isinstance(s, Move))
    last_wait = max(i for i in range(first_move) if isinstance(steps[i], WaitPeer))
    wait = steps[last_wait]
    assert wait.peer == "R1" and wait.count == 5
    after = sum(s.seconds for s in steps[last_wait:first_move] if isinstance(s, Dwell))
    cleared = published[wait.count] + after
    assert published[wait.count] > full_published[wait.count] + 4.0  # 12.8 s against 7.1 s
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    start = rig_axes("R2", 1)
    moving = next(
        f for f in range(1, bpy.context.scene.frame_end + 1) if np.abs(rig_axes("R2", f) - start).max() > 1e-6
    )
    t_move = (moving - 1) * SPF
    assert cleared - 1e-6 < t_move <= cleared + 2 * SPF + 1e-6, (t_move, cleared)
    # K1's vacuum switches on when R1's program sets its output: its hook grips at that frame, not at
    # the plan's grip (2.16 s)
    grip = outputs[("R1.G1", True)]
    ply = bpy.data.objects["ply_K1"]
    strength = next(fc for fc in fcurves(ply) if fc.data_path == 'modifiers["hook_R1.G1"].strength')
    frames = [kp.co[0] for kp in strength.keyframe_points if kp.co[1] == 1.0]
    assert frames == [1 + round(grip / SPF)] and grip > 2.16 + 1.0
    # longer than at 100 %, and every ply laid
    assert rep["replay"]["makespan_s"] > full["replay"]["makespan_s"] + 10.0
    assert rep["replay"]["waits"]["R2"]["blocked_s"] > 5.0
    assert set(rep["plies"]) == {"K1", "K4"}
    for p, v in rep["plies"].items():
        assert not v["breakaway"] and v["deviation_rms_mm"] is not None, (p, v)
    assert rep["summary"]["collisions"] == 0
