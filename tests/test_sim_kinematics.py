"""The closed-form arm solver and the plan → waypoint timing (pure Python, no bpy)."""

from __future__ import annotations

import numpy as np
import pytest
from plyteam.core.motion.kinematics import ArmGeometry, fk, ik


def test_ik_inverts_fk_over_the_workspace():
    geom = ArmGeometry()
    rng = np.random.default_rng(1)
    for _ in range(300):
        q = rng.uniform([-3, -0.8, -1.2, -3, -2, -3], [3, 1.2, 1.2, 3, 2, 3])
        target = fk(geom, q)
        q2, err = ik(geom, target, q + rng.normal(0, 0.05, 6))
        assert err < 1e-9
        assert np.allclose(fk(geom, q2), target, atol=1e-9)


def test_ik_reports_how_far_an_unreachable_target_is():
    geom = ArmGeometry()
    pose = np.eye(4)
    pose[:3, 3] = (6.0, 0.0, 1.0)
    _, err = ik(geom, pose)
    reach = geom.l2 + geom.l3 + geom.d6 + geom.a1
    assert err == pytest.approx(6.0 - reach, abs=0.4) and err > 1.0


@pytest.mark.slow
def test_waypoints_put_the_gripper_on_the_grip_and_drop_frames(tmp_path):
    from plyteam.core.motion.layout import contact_frame, load_layout
    from plyteam.core.motion.timeline import ply_events, robot_waypoints
    from sim_plans import make_plan

    doc = make_plan(tmp_path / "plan.json", ["P07"], ["R1"])
    layout = load_layout(tmp_path / "plan.json")
    wps = robot_waypoints(layout)["R1"]
    pick, place = doc["actions"][0], doc["actions"][1]
    ev = ply_events(layout)["P07"]
    grip = next(w for w in wps if w.label == "grip")
    release = next(w for w in wps if w.label == "release")
    assert grip.t == pytest.approx(ev.grip) and release.t == pytest.approx(place["end_s"])
    for g in pick["grips"]:
        assert np.allclose(grip.contacts[g["gripper"]], contact_frame(g))
    for d in place["drops"]:
        assert np.allclose(release.contacts[d["gripper"]], contact_frame(d))
    assert wps[0].label == "home" and wps[-1].label == "home"
    assert [w.t for w in wps] == sorted(w.t for w in wps)
    # the flat pattern on the table puts each grip's uv point exactly under its gripper
    flat = layout.ply("P07").flat
    book_uv = np.array([g["uv_mm"] for g in pick["grips"]])
    from plyteam.core.inputs.plybook import load_plybook

    uv = load_plybook(layout.meta["plybook"]).ply("P07").uv
    for g, u in zip(pick["grips"], book_uv, strict=True):
        i = int(np.argmin(np.linalg.norm(uv - u, axis=1)))
        assert np.allclose(flat[i] * 1000, g["position_mm"], atol=0.5)


@pytest.mark.slow
def test_resampled_ply_keeps_its_drape_and_outline():
    from plyteam.core.inputs.plybook import load_plybook
    from plyteam.core.motion.layout import resample_ply
    from sim_plans import SAMPLE

    ply = load_plybook(SAMPLE).ply("P14")
    uv, verts, faces = resample_ply(ply.uv, ply.vertices, ply.faces, ply.outline, 60.0)
    assert 200 < len(uv) < len(ply.uv) and faces.max() < len(uv)
    r = np.hypot(verts[:, 1], verts[:, 2] - 800.0)  # the sample mould: radius 1000 about z = 800
    r0 = np.hypot(ply.vertices[:, 1], ply.vertices[:, 2] - 800.0)
    assert abs(r.mean() - r0.mean()) < 1.0 and r.max() - r.min() < 2.0
    assert abs(uv[:, 0].max() - ply.uv[:, 0].max()) < 1.0 and abs(uv[:, 1].max() - ply.uv[:, 1].max()) < 1.0
