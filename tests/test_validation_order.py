"""Validation order and structured ids: the robots-only motion check needs no cloth data, the simulation
refuses a plybook without a material class before Blender starts, and a cell whose robots are called
``KR-210``/``KR-120`` with grippers ``G1``.. (no ``R1.`` prefix) plans, lays out and maps collisions."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from analysis_helpers import rect_ply, write_book
from plyteam.core.base.errors import InputError
from plyteam.core.checks.plan_check import verify
from plyteam.core.cli.main import main
from plyteam.core.model.plan import load_plan, schedule_of
from plyteam.core.motion.layout import load_layout
from plyteam.core.motion.timeline import robot_waypoints
from plyteam.core.planning.run import load_instance
from plyteam.core.planning.verify import map_collision
from plyteam.core.synthetic.books import cell_document

NO_CLASS = {"name": "mystery", "air_permeable": False, "areal_weight_gsm": 300}
IDS = {"R1": "KR-210", "R2": "KR-120"}
GRIPPERS = {"R1.G1": "G1", "R1.G2": "G2", "R2.G1": "G3", "R2.G2": "G4", "R2.G3": "G5"}


def _plan(folder: Path, material: dict | None = None, cell: dict | None = None) -> Path:
    plies = [rect_ply("A", 1, 500, -200, 700, 300, n=60), rect_ply("B", 2, 2200, -250, 1400, 350, n=60)]
    if material is not None:
        for p in plies:
            p["material"] = material
    book = write_book(folder, plies, cell)
    out = folder / "plan.json"
    assert (
        main(
            [
                "plan",
                "--no-verify",
                "--no-workspace-model",
                str(book),
                "--approach",
                "traditional",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    return out


def test_motion_check_layout_needs_no_material_class(tmp_path):
    plan = _plan(tmp_path, NO_CLASS)
    robots_only = load_layout(plan, cloth=False)  # what `batch --robots-only` (plan --verify) loads
    assert [p.id for p in robots_only.plies] == ["A", "B"] and all(p.drape is None for p in robots_only.plies)
    assert set(robot_waypoints(robots_only)) == {"R1", "R2"}
    with pytest.raises(InputError, match=r"material 'mystery' has no 'class'"):
        load_layout(plan)  # the cloth needs it


def test_simulate_refuses_a_classless_material_before_blender(tmp_path, capsys, monkeypatch):
    import subprocess

    plan = _plan(tmp_path, NO_CLASS)
    verify(load_plan(plan), plan)  # the plan itself is fine (the motion check's view)
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: pytest.fail("the Blender child was started"))
    assert main(["simulate", str(plan), "--few-plies", "--out", str(tmp_path / "v.avi")]) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "ply A: material 'mystery' has no 'class'" in lines[0], lines


def _renamed_cell() -> dict:
    cell = cell_document(4000.0)
    for r in cell["robots"]:
        r["id"] = IDS[r["id"]]
        for g in r["grippers"]:
            g["id"] = GRIPPERS[g["id"]]
    return cell


def test_hyphenated_robot_ids_and_plain_gripper_ids_plan_and_lay_out(tmp_path):
    plan = _plan(tmp_path, cell=_renamed_cell())
    doc = json.loads(plan.read_text())
    assert doc["robots"] == ["KR-210", "KR-120"]
    own = {"KR-210": {"G1", "G2"}, "KR-120": {"G3", "G4", "G5"}}
    returns = [a for a in doc["actions"] if a["kind"] == "return"]
    assert returns
    for a in returns:  # each robot returns with its own grippers (by hand from the cell above)
        (robot,) = a["robots"]
        assert a["grippers"] and set(a["grippers"]) <= own[robot], a
    instance = verify(load_plan(plan), plan)  # the full schedule check with the structured ids
    layout = load_layout(plan, cloth=False)
    wps = robot_waypoints(layout)
    for rid in ("KR-210", "KR-120"):  # every robot that works has its grip and drop waypoints
        if any(rid in a["robots"] for a in doc["actions"]):
            labels = {w.label for w in wps[rid]}
            assert {"grip", "drop"} <= labels, (rid, labels)
    # a collision between the two hyphenated robots maps to their phase pairs; one with the tool to the robot
    schedule = schedule_of(doc)
    both = [a for a in schedule.actions if a.kind == "place"]
    t = both[0].start_s + 0.5 * (both[0].end_s - both[0].start_s)
    m = map_collision(instance, doc, {"between": ["KR-210", "KR-120"], "time_s": [t, t]}, 1e4)
    assert {p[0] for p in m.phases} <= {"KR-210", "KR-120"} and m.phases
    m = map_collision(instance, doc, {"between": ["KR-210", "tool"], "time_s": [t, t]}, 1e4)
    assert {p[0] for p in m.phases} <= {"KR-210"}


def test_instance_of_the_renamed_cell_gives_each_gripper_its_robot(tmp_path):
    book = write_book(tmp_path, [rect_ply("A", 1, 500, -200, 700, 300, n=60)], _renamed_cell())
    instance, _b, _c = load_instance(book)
    owner = {g: r for r, gs in {"KR-210": "G1 G2", "KR-120": "G3 G4 G5"}.items() for g in gs.split()}
    for opt in instance.options_of("A"):
        assert opt.gripper_robots == tuple(owner[g] for g in opt.grippers)
        for r in opt.robots:
            assert opt.grippers_of(r) and all(owner[g] == r for g in opt.grippers_of(r))
