"""The CAD-only sample (STEP mould + DXF flat patterns + seeds) goes through analyze and plan.

Physics check per ply: a pin-jointed net keeps every segment's length, so a cell sheared by g keeps
cos(g) of its flat area: draped / flat area lies in [cos(max shear), 1] (plus the mesh's chord error).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.cli.main import main

BOOK = Path(__file__).resolve().parents[1] / "samples" / "wingskin" / "plybook.json"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("wing")
    assert main(["analyze", str(BOOK), "--out", str(out / "analysis.json"), "--quiet"]) == 0
    assert (
        main(
            [
                "plan",
                "--no-verify",
                "--no-workspace-model",
                str(BOOK),
                "--approach",
                "optimal",
                "--time-limit",
                "20",
                "--out",
                str(out / "plan.json"),
            ]
        )
        == 0
    )
    return json.loads((out / "analysis.json").read_text()), json.loads((out / "plan.json").read_text())


@pytest.mark.slow
def test_every_ply_draped_and_placeable(run):
    analysis, _plan = run
    plies = {p["id"]: p for p in analysis["plies"]}
    assert set(plies) == {"S1", "D1", "D2", "L1", "H1", "S2"} and analysis["infeasible"] == []
    for p in plies.values():
        assert p["max_shear_deg"] is not None and not p["shear_locked"]
        ratio = p["draped_area_mm2"] / p["area_mm2"]
        assert np.cos(np.radians(p["max_shear_deg"])) - 2e-3 <= ratio <= 1.0 + 2e-3, p["id"]
        assert p["gripper_options"]
    assert {o["kind"] for o in plies["S1"]["gripper_options"]} == {"team"}  # 2 m: rims 1810 mm apart
    assert {o["kind"] for o in plies["L1"]["gripper_options"]} == {"single"}
    # S2 lies on S1, D1, D2 (and L1, H1 where they are): the stack is in the geometry and the order
    assert ["S1", "S2"] in analysis["dependencies"] and ["D2", "S2"] in analysis["dependencies"]


@pytest.mark.slow
def test_plan_places_every_ply_once_in_stacking_order(run):
    analysis, plan = run
    place = {a["ply"]: a for a in plan["actions"] if a["kind"] == "place"}
    assert sorted(place) == ["D1", "D2", "H1", "L1", "S1", "S2"]
    for lower, upper in analysis["dependencies"]:
        assert place[upper]["start_s"] >= place[lower]["end_s"] - 1e-6, (lower, upper)
