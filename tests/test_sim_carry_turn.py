"""One arm's grippers carry a ply as one body: their spacing is kept when the ply turns on the way.

Reference: a rigid turn. Two grippers a distance d apart that the ply's drop turns by θ about the
vertical stay d apart all the way (each at the centre plus its held offset turned by u·θ). Blending
each gripper's frame on its own straight path cuts the corner instead: at the middle they are
d·cos(θ/2) apart (the dome's G2, turned 84°, was carried with its pads 230 mm closer than gripped:
its outer corner folded under and was pressed in, 25 mm RMS off target).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.motion import timeline

ROOT = Path(__file__).resolve().parents[1]


def _frame(p, yaw: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = timeline._rot_z(yaw)
    m[:3, 3] = p
    return m


@pytest.mark.parametrize("theta_deg", [30.0, 84.0, 150.0])
def test_a_turned_pair_of_grippers_keeps_its_spacing(theta_deg):
    th, d = np.radians(theta_deg), 0.874
    held = {"a": _frame([0.0, 0.0, 1.0], 0.0), "b": _frame([d, 0.0, 1.0], 0.0)}
    c1 = np.array([2.0, 1.0, 1.2])
    off = 0.5 * d * np.array([np.cos(th), np.sin(th), 0.0])
    over = {"a": _frame(c1 - off, th), "b": _frame(c1 + off, th)}
    mid = {g: timeline._blend(held[g], over[g], 0.5) for g in held}
    for m in mid.values():
        m[2, 3] = 1.6
    c0, cm = np.array([d / 2, 0.0, 1.0]), np.array([0.5 * (d / 2 + c1[0]), 0.5, 1.6])
    for u in np.linspace(0.0, 1.0, 17):
        got = timeline.carried_path(held, mid, over, u)
        centre = c0 + 2 * u * (cm - c0) if u <= 0.5 else cm + (2 * u - 1) * (c1 - cm)
        turn = timeline._rot_z(u * th)
        for g, sign in (("a", -1.0), ("b", 1.0)):
            want = centre + turn @ np.array([sign * d / 2, 0.0, 0.0])
            assert np.allclose(got[g][:3, 3], want, atol=1e-9)
            assert np.allclose(got[g][:3, :3], turn, atol=1e-9)
    for u, want in ((0.0, held), (1.0, over)):
        got = timeline.carried_path(held, mid, over, u)
        assert all(np.allclose(got[g], want[g]) for g in want)
    # what each gripper on its own path did: d·cos(θ/2) apart at the middle
    alone = {g: timeline._path_point(held[g], mid[g], over[g], 0.5) for g in held}
    gap = np.linalg.norm(alone["a"][:3, 3] - alone["b"][:3, 3])
    assert gap == pytest.approx(d * np.cos(th / 2), rel=1e-6)


def _plan(tmp_path: Path, book: str) -> Path:
    plan = tmp_path / "plan.json"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "plan",
            "--no-verify",
            "--no-workspace-model",
            str(ROOT / book),
        ]
        + ["--approach", "parallel", "--out", str(plan)],
        check=True,
        capture_output=True,
        cwd=tmp_path,
    )
    return plan


@pytest.mark.slow
def test_the_dome_plans_transports_keep_each_arms_gripper_spacing(tmp_path):
    """Every transport of the dome's parallel plan (gores turned up to 84° between table and mould): an
    arm's two pads stay between their gripped and their drop spacing (± 1 mm) all the way."""
    from plyteam.core.motion.layout import load_layout

    layout = load_layout(_plan(tmp_path, "samples/dome/plybook.json"), None, None)
    checked = 0
    for wps in timeline.robot_waypoints(layout, 1.0).values():
        seg: list[float] = []
        for w in wps:
            if len(w.contacts) != 2:
                seg = []
                continue
            a, b = (f[:3, 3] for f in w.contacts.values())
            if w.label == "clear":
                seg = [float(np.linalg.norm(a - b))]
            elif seg and w.label in ("transport", "over"):
                seg.append(float(np.linalg.norm(a - b)))
                if w.label == "over":
                    lo, hi = min(seg[0], seg[-1]), max(seg[0], seg[-1])
                    assert lo - 1e-3 <= min(seg) and max(seg) <= hi + 1e-3, seg
                    checked += 1
                    seg = []
    assert checked >= 8  # every gore, the cap and the flange plies carried by one arm's two pads


@pytest.mark.slow
def test_a_team_carries_its_ply_as_one_body(tmp_path):
    """The sample's wraps (one pad of each robot, turned 90° between table and mould): the two robots'
    pads stay between their gripped and their over-the-crown spacing at every transport waypoint, and
    turn together. Each robot blending its own pad had them 30 % closer at mid-transport."""
    from plyteam.core.motion.layout import load_layout

    layout = load_layout(_plan(tmp_path, "samples/semicylinder/plybook.json"), None, None)
    wps = timeline.robot_waypoints(layout, 1.0)
    turned = 0
    for a in layout.document.to_json()["actions"]:
        if a["kind"] != "place" or len(a["robots"]) != 2:
            continue
        at: dict[float, dict[str, np.ndarray]] = {}
        for robot in a["robots"]:
            for w in wps[robot]:
                if a["start_s"] <= w.t <= a["end_s"] and w.label in ("clear", "transport", "over"):
                    at.setdefault(round(w.t, 9), {}).update(w.contacts)
        both = [c for c in at.values() if len({g.split(".")[0] for g in c}) == 2]
        assert len(both) == len(at) >= timeline.TRANSPORT_STEPS, "the team's waypoints share their times"
        gaps = [float(np.linalg.norm(c[max(c)][:3, 3] - c[min(c)][:3, 3])) for c in both]
        lo, hi = min(gaps[0], gaps[-1]), max(gaps[0], gaps[-1])
        assert lo - 1e-3 <= min(gaps) and max(gaps) <= hi + 1e-3, (a["ply"], gaps)
        x0, x1 = (c[max(c)][:3, 3] - c[min(c)][:3, 3] for c in (both[0], both[-1]))
        if abs(np.degrees(np.arctan2(x0[0] * x1[1] - x0[1] * x1[0], x0[:2] @ x1[:2]))) > 60:
            turned += 1
    assert turned >= 1  # the sample's wraps turn 90°: the case blending per robot got wrong
