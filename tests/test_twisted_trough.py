"""``plyteam generate --tool twisted-trough``: long courses draped by the net on a twisted female mould.

Checked against the mould written out again here from its parameters (``generator.surface``): a point
at station x is turned back by the twist phi(x) = twist (x / L - 1/2) into the untwisted cross-section,
where the trough is the circle of radius R about (0, R) above the bottom line; the distance to that
circle in the plane x = const bounds the distance to the surface from above (the circle's nearest point
is a surface point), so "within 0.5 mm" holds for the true distance too.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from plyteam.core.cli.main import main
from plyteam.core.geometry.meshing import outline_loops
from plyteam.core.inputs.plybook import _read_mesh

pytestmark = pytest.mark.slow  # generating and draping the courses: ~10 s

N = 6


@pytest.fixture(scope="module")
def trough(tmp_path_factory):
    out = tmp_path_factory.mktemp("trough")
    assert main(["generate", "--tool", "twisted-trough", "--plies", str(N), "--seed", "3", str(out)]) == 0
    assert main(["analyze", str(out / "plybook.json"), "--out", str(out / "analysis.json")]) == 0
    return (
        out,
        json.loads((out / "plybook.json").read_text()),
        json.loads((out / "analysis.json").read_text()),
    )


def in_section(s: dict, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance (mm) from the trough's circle in the plane x = const, and the arc from the bottom line."""
    phi = np.radians(s["twist_deg"]) * (pts[:, 0] / s["length_mm"] - 0.5)
    y, z = pts[:, 1], pts[:, 2] - s["bottom_z_mm"]
    yl, zl = np.cos(phi) * y + np.sin(phi) * z, -np.sin(phi) * y + np.cos(phi) * z
    r = s["radius_mm"]
    return np.abs(np.hypot(yl, zl - r) - r), r * np.arctan2(yl, r - zl)


def test_every_course_has_a_gripper_option(trough):
    _out, doc, analysis = trough
    assert doc["generator"]["tool"] == "twisted-trough" and len(doc["plies"]) == N
    assert [p["id"] for p in analysis["plies"]] == [f"S{k + 1:03d}" for k in range(N)]
    assert all(len(p["gripper_options"]) >= 1 for p in analysis["plies"])
    assert analysis["infeasible"] == []
    # courses in the same lane lie one on another: each of the second layer on its first-layer one
    assert sorted(map(tuple, analysis["dependencies"])) == [
        ("S001", "S004"),
        ("S002", "S005"),
        ("S003", "S006"),
    ]


def test_courses_lie_on_the_twisted_mould(trough):
    out, doc, _a = trough
    s = doc["generator"]["surface"]
    assert s["twist_deg"] == 60.0 and s["length_mm"] == 4000.0
    tool, _tf, _uv = _read_mesh(out / "meshes/tool.obj", "tool", need_uv=False)
    off, _arc = in_section(s, tool)
    assert off.max() < 1e-3  # the tool mesh's vertices are on the analytic mould (OBJ: 4 decimals)
    for k, p in enumerate(doc["plies"]):
        v, f, uv = _read_mesh(out / p["mesh"], p["id"], need_uv=True)
        off, arc = in_section(s, v)
        assert off.max() < 0.5, p["id"]
        assert np.abs(arc).max() < s["half_arc_mm"], p["id"]  # within the mould's rims
        # seeded at its middle on its lane's centre line (arc -500, 0, 500 mm), 0.5 m wide across it there
        mid = v[np.abs(uv[:, 0] - 1875.0) < 30.0]
        _o, mid_arc = in_section(s, mid)
        lane = (-500.0, 0.0, 500.0)[k % 3]
        assert mid_arc.min() == pytest.approx(lane - 250.0, abs=3.0), p["id"]
        assert mid_arc.max() == pytest.approx(lane + 250.0, abs=3.0), p["id"]
        flat, _o, _h = outline_loops(uv, f)
        assert flat.area == pytest.approx(3750 * 500, rel=1e-6)  # nothing trimmed: the lanes are inside
        # the course runs the mould's length and turns with it: its ends' across-directions differ by
        # the twist between them (60 deg x 3.75 m / 4 m = 56.25 deg) seen along X
        ang = [end_angle(v[uv[:, 0] < 1.0]), end_angle(v[uv[:, 0] > 3749.0])]
        assert ang[1] - ang[0] == pytest.approx(56.25, abs=3.0), p["id"]


def end_angle(pts: np.ndarray) -> float:
    """Direction (deg from +Y toward +Z) of a course's end seen along X: its points' principal axis."""
    c = pts[:, 1:] - pts[:, 1:].mean(axis=0)
    d = np.linalg.svd(c, full_matrices=False)[2][0]
    d = -d if d[0] < 0 else d
    return float(np.degrees(np.arctan2(d[1], d[0])))
