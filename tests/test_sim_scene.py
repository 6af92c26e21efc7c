"""The simulated cell with the bpy module: rig poses, vacuum pins, settling, collisions, video, CLI.

One- or two-ply plans of the 23-ply sample, in few-plies mode (two plies, the calibrated cloth). The tests that only look at the as-planned
P08 plan share one simulation of it (``p08_simulated`` / ``p08_scene`` in conftest.py: its report, and
its baked scene reopened from the .blend); the others build their own scene (``build_scene`` starts
from factory settings).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

from plyteam.core.base.errors import InputError  # noqa: E402
from plyteam.core.model.sim_options import SimOptions  # noqa: E402
from plyteam.core.motion.layout import contact_frame  # noqa: E402
from plyteam.plyteam_addon.sim import pipeline  # noqa: E402
from plyteam.plyteam_addon.sim.checks import cloth_coords  # noqa: E402
from plyteam.plyteam_addon.sim.motion_check import motion_check  # noqa: E402
from sim_plans import make_plan  # noqa: E402

pytestmark = pytest.mark.bpy
QUICK = SimOptions(few_plies=True)


def _matrix(name: str) -> np.ndarray:
    return np.array(bpy.data.objects[name].matrix_world)


def _pose_error(m: np.ndarray, want: np.ndarray) -> tuple[float, float]:
    pos = float(np.linalg.norm(m[:3, 3] - want[:3, 3]))
    cos = np.clip((np.trace(m[:3, :3].T @ want[:3, :3]) - 1) / 2, -1, 1)
    return pos, float(np.degrees(np.arccos(cos)))


@pytest.fixture
def one_ply(p08_plan):
    # P08, a 0.15 m² doubler (was P07: both land within tolerance once the plan's pad directions are
    # exact, see sim_plans._pose; the pads bend as the snake does, never onto the target)
    return p08_plan


def test_gripper_is_at_the_grip_pose_at_the_grip_frame_and_at_the_drop_pose_at_release(one_ply, p08_scene):
    _, doc = one_ply
    info = p08_scene
    rig, ply = info.rigs[0], info.ply_rigs[0]
    scene = bpy.context.scene
    pick, place = doc["actions"][0], doc["actions"][1]
    scene.frame_set(ply.grip_frame)
    for g in pick["grips"]:
        pos, ang = _pose_error(_matrix(rig.grippers[g["gripper"]]), contact_frame(g))
        assert pos < 0.002 and ang < 0.5
    scene.frame_set(ply.release_frame)
    for d in place["drops"]:
        pos, ang = _pose_error(_matrix(rig.grippers[d["gripper"]]), contact_frame(d))
        assert pos < 0.002 and ang < 0.5
    # and the arm's flange really carries the beam: the wrist is not left behind
    assert rig.max_ik_error_m < 1e-6


def test_pinned_footprint_follows_the_gripper_until_release_then_stays_on_the_tool(p08_scene):
    info = p08_scene
    rig, ply = info.rigs[0], info.ply_rigs[0]
    ob = bpy.data.objects[ply.object]
    scene = bpy.context.scene
    offsets_held, offsets_after = [], []
    for f in range(info.frame_start, ply.freeze_frame + 1):
        scene.frame_set(f)
        co = cloth_coords(ob, bpy.context.evaluated_depsgraph_get())
        for gid, idx in ply.footprints.items():
            local = np.linalg.inv(_matrix(rig.grippers[gid])) @ np.append(co[idx].mean(0), 1.0)
            (offsets_held if ply.grip_frame <= f <= ply.release_frame else offsets_after).append(
                (f, np.linalg.norm(local[:3]))
            )
    moving = [d for f, d in offsets_held]
    assert max(moving) < 0.03  # within 3 cm of the pad centre all the way from grip to release
    after = [d for f, d in offsets_after if f > ply.release_frame + 4]
    assert after and max(after) > 0.15  # the gripper retreats; the footprint does not follow


def test_a_dropped_ply_settles_on_the_tool_near_its_target(p08_simulated):
    doc = p08_simulated.report
    p = doc["plies"]["P08"]
    assert p["deviation_rms_mm"] < 10 and p["deviation_max_mm"] < 40
    assert p["breakaway"] is False
    assert doc["collisions"] == [] and doc["ok"] is True


def test_a_deliberately_colliding_plan_is_reported(tmp_path):
    """The plan as made has no R1 / R2 collision, the same plan with P10 dropped onto P07 at the same time
    is reported by the full simulation. The first half needs no cloth bake: the motion check (the same
    rigs, timeline and robot-parts collision test, sampled at every frame and between) finds every
    collision the simulation's checks would, so its clean result is the stronger statement."""
    doc = make_plan(tmp_path / "ok.json", ["P07", "P10"], ["R1", "R2"])
    clean = motion_check(tmp_path / "ok.json", QUICK)
    assert clean.samples > 0 and not [c for c in clean.collisions if c.between == ("R1", "R2")]
    # R2 drops P10 at the same time as R1 drops P07, onto the very same spot
    r1 = {a["kind"]: a for a in doc["actions"] if a["ply"] == "P07"}
    shift = r1["pick"]["start_s"] - next(a for a in doc["actions"] if a["ply"] == "P10")["start_s"]
    for a in doc["actions"]:
        if a["ply"] == "P10":
            a["start_s"] += shift
            a["end_s"] += shift
            if a["kind"] == "place":
                a["drops"] = [{**d, "gripper": f"R2.G{i + 1}"} for i, d in enumerate(r1["place"]["drops"])]
                a["axis"]["R2"]["to_mm"] = r1["place"]["axis"]["R1"]["to_mm"]
            if a["kind"] == "return":
                a["axis"]["R2"]["from_mm"] = r1["place"]["axis"]["R1"]["to_mm"]
    doc["makespan_s"] = max(a["end_s"] for a in doc["actions"])
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    info = pipeline.build_scene(tmp_path / "bad.json", QUICK)
    pipeline.bake(info)
    report = pipeline.run_checks(info).to_json()
    hits = [c for c in report["collisions"] if c["between"] == ["R1", "R2"]]
    assert hits and not report["ok"]
    assert (
        all(p.startswith("R1") and "/R2" in p for c in hits for p in c["parts_seen"])
        and hits[0]["parts_seen"]
    )
    assert any("collision R1 / R2" in f for f in report["flagged"])


def test_plan_errors_are_clear(tmp_path, one_ply):
    path, doc = one_ply
    bad = dict(doc, schema="plyteam.plan/0")
    (tmp_path / "v0.json").write_text(json.dumps(bad))
    with pytest.raises(InputError, match="schema"):
        pipeline.build_scene(tmp_path / "v0.json", QUICK)
    alien = json.loads(json.dumps(doc))
    alien["plies"] = ["P99"]
    for a in alien["actions"]:
        a["ply"] = "P99"
    (tmp_path / "alien.json").write_text(json.dumps(alien))
    with pytest.raises(InputError, match="P99 are not in the plybook"):
        pipeline.build_scene(tmp_path / "alien.json", QUICK)


def test_cli_quick_render_writes_an_avi_with_every_frame_and_a_report(tmp_path, one_ply):
    path, _ = one_ply
    out = tmp_path / "out" / "video.avi"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "simulate",
            str(path),
            "--few-plies",
            "--out",
            str(out),
            "--blend",
            str(out.parent / "scene.blend"),
            "--workers",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    report = json.loads((out.parent / "simulation.json").read_text())
    first, last = report["frames"]
    assert report["timings_s"]["render_workers"] == 2  # two frame ranges rendered apart, joined by remuxing
    import av

    with av.open(str(out)) as c:
        pts = [f.pts for f in c.decode(video=0)]
    assert pts == list(range(last - first + 1))  # every frame once, in order
    assert "rendered frame" in r.stdout and "checks: ok" in r.stdout
    assert sorted(p.name for p in out.parent.iterdir()) == ["scene.blend", "simulation.json", "video.avi"]
    head = (out.parent / "scene.blend").read_bytes()[:7]
    assert head.startswith((b"BLENDER", b"\x28\xb5\x2f\xfd"))  # plain or zstd-compressed .blend


def test_cli_bad_plan_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "p.json").write_text('{"schema": "plyteam.plan/9"}')
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "simulate",
            str(tmp_path / "p.json"),
            "--few-plies",
            "--out",
            str(tmp_path / "v.avi"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert "schema is 'plyteam.plan/9', expected 'plyteam.plan/1' or 'plyteam.plan/2'" in lines[0]
    assert not (tmp_path / "v.avi").exists()


def test_without_opengl_workbench_falls_back_to_cycles_with_a_warning(tmp_path, one_ply):
    path, _ = one_ply
    out = tmp_path / "v.avi"
    env = dict(os.environ, __EGL_VENDOR_LIBRARY_FILENAMES=str(tmp_path / "no-egl-vendor.json"))
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "simulate",
            str(path),
            "--few-plies",
            "--out",
            str(out),
            "--resolution",
            "64x36",
            "--samples",
            "1",
            "--frame-end",
            "4",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert "no OpenGL for Workbench: rendering with Cycles instead" in r.stderr
    report = json.loads((tmp_path / "simulation.json").read_text())
    # frames 1-4 are the first 2.5 process seconds (20 s per video second at 24 fps): P08 is still at the
    # table, released only later, so it never settles on the tool and the verdict is FAIL, exit code 1
    p = report["plies"]["P08"]
    assert p["frames"]["release"] > 4 and p["deviation_rms_mm"] is None
    assert p["verdict"] == "FAIL" and p["reasons"] == ["never settled on the tool (no deviation measured)"]
    assert report["ok"] is False and r.returncode == 1, r.stderr  # the exit code is the report's verdict
    assert report["timings_s"]["engine"] == "cycles" and report["frames"] == [1, 4]
    import av

    with av.open(str(out)) as c:
        assert sum(1 for _ in c.decode(video=0)) == 4
