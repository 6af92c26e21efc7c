"""Honest verdicts: the simulation sees a wrong drop, grippers too close or too far apart (bpy).

One small ply of the sample per test (P08 0.15 m², P10 0.5 m²), explicit gripper positions, the
cell's acceptance limits (``checks`` in docs/cell.md). The physics never looks at the draped target:
moving the drops moves the ply, and the deviation says by how much. P08 as planned is the session's
shared simulation (``p08_simulated`` in conftest.py); the moved and regripped plans are simulated here.
"""

from __future__ import annotations

import json

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

from plyteam.core.model.sim_options import SimOptions  # noqa: E402
from plyteam.plyteam_addon.sim import pipeline  # noqa: E402
from sim_plans import make_plan  # noqa: E402

pytestmark = pytest.mark.bpy


def _simulate(path) -> dict:
    info = pipeline.build_scene(path, SimOptions(few_plies=True))
    pipeline.bake(info)
    return pipeline.run_checks(info).to_json()


def _places(doc: dict, ply: str) -> dict:
    return next(a for a in doc["actions"] if a["kind"] == "place" and a["ply"] == ply)


def test_a_ply_laid_as_planned_is_within_tolerance_and_ok_and_pictured(p08_simulated):
    doc = p08_simulated.report  # pipeline.simulate(plan, quick, heatmap=...)
    assert p08_simulated.heatmap.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert doc["heatmap"] == str(p08_simulated.heatmap.resolve())
    p = doc["plies"]["P08"]
    assert p["deviation_rms_mm"] < doc["acceptance"]["placement_tolerance_mm"]
    assert (
        p["verdict"] == "ok"
        and doc["ok"] is True
        and p["class_defaults_used"] == ["bending_length_mm", "shear"]
    )


def test_drops_moved_by_a_known_offset_give_that_offset_back_and_fail(tmp_path, p08_plan):
    _, plan = p08_plan
    offset_mm = 100.0
    for d in _places(plan, "P08")["drops"]:
        d["position_mm"][0] += offset_mm
    (tmp_path / "moved.json").write_text(json.dumps(plan))
    doc = _simulate(tmp_path / "moved.json")
    p = doc["plies"]["P08"]
    assert p["deviation_rms_mm"] == pytest.approx(offset_mm, rel=0.15)
    # a shift along the mould's axis lies within its surface: the reason says so
    assert p["deviation_in_plane_rms_mm"] > 5 * p["deviation_normal_rms_mm"]
    assert any("mostly in-plane" in r for r in p["reasons"])
    assert p["verdict"] == "FAIL" and any("off target" in r for r in p["reasons"]) and doc["ok"] is False


def test_grippers_too_far_apart_tear_the_ply_away(tmp_path, p08_plan):
    _, plan = p08_plan
    drops = _places(plan, "P08")["drops"]
    a, b = (np.asarray(d["position_mm"], float) for d in drops)
    grow = 0.06 * (b - a)  # the pads 12 % further apart than the flat ply between them
    drops[0]["position_mm"] = (a - grow).tolist()
    drops[1]["position_mm"] = (b + grow).tolist()
    (tmp_path / "far.json").write_text(json.dumps(plan))
    doc = _simulate(tmp_path / "far.json")
    p = doc["plies"]["P08"]
    assert p["breakaway"] is True and p["gripper_stretch"] > doc["acceptance"]["breakaway_stretch"]
    assert any("breakaway" in r for r in p["reasons"]) and doc["ok"] is False


def test_grippers_too_close_let_the_ply_sag_past_the_cells_limit(tmp_path):
    plan = make_plan(tmp_path / "close.json", ["P10"], ["R1"], spread=0.04)
    grips = next(a for a in plan["actions"] if a["kind"] == "pick")["grips"]
    spacing = np.linalg.norm(np.subtract(grips[0]["uv_mm"], grips[1]["uv_mm"]))
    assert spacing < 150  # the two pads next to each other in the middle of a 1.1 m long ply
    doc = _simulate(tmp_path / "close.json")
    p = doc["plies"]["P10"]
    assert p["sag_mm"] > doc["acceptance"]["max_sag_mm"] and any("sags" in r for r in p["reasons"])
    assert doc["ok"] is False
    wide = make_plan(tmp_path / "wide.json", ["P10"], ["R1"], spread=0.3)
    assert wide and _simulate(tmp_path / "wide.json")["plies"]["P10"]["sag_mm"] < p["sag_mm"] / 2
