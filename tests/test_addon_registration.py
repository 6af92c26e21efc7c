"""The add-on registers and unregisters cleanly; the panel's facts and the operators' error reports."""

from __future__ import annotations

import json
import os
import tempfile

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="plyteam-bur-"))

import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import plyteam  # noqa: E402
from plyteam.plyteam_addon import registration  # noqa: E402

pytestmark = pytest.mark.bpy

OPERATORS = ("plan", "simulate", "plan_and_simulate", "render")
PANELS = ("VIEW3D_PT_plyteam", "VIEW3D_PT_plyteam_render", "VIEW3D_PT_plyteam_results")


def _operator_registered(name: str) -> bool:
    try:
        getattr(bpy.ops.plyteam, name).get_rna_type()
    except KeyError:
        return False
    return True


@pytest.fixture
def addon():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    plyteam.register()
    try:
        yield bpy.context.scene.plyteam
    finally:
        plyteam.unregister()


def test_register_then_unregister_leaves_nothing_behind():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    for _ in range(2):  # a second cycle proves unregister really removed everything
        plyteam.register()
        assert all(_operator_registered(op) for op in OPERATORS)
        assert all(hasattr(bpy.types, p) for p in PANELS)
        assert all(cls.is_registered for cls in registration.classes())
        assert bpy.context.scene.plyteam.approach == "parallel"
        plyteam.unregister()
        assert not any(_operator_registered(op) for op in OPERATORS)
        assert not any(hasattr(bpy.types, p) for p in PANELS)
        assert not hasattr(bpy.types.Scene, "plyteam")
        assert not any(cls.is_registered for cls in registration.classes())


def test_operators_and_panel_have_the_advertised_names(addon):
    assert {cls.bl_idname for cls in registration.classes() if issubclass(cls, bpy.types.Operator)} == {
        f"plyteam.{op}" for op in OPERATORS}
    panel = bpy.types.VIEW3D_PT_plyteam
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_category, panel.bl_label) == (
        "VIEW_3D", "UI", "PlyTeam", "PlyTeam")
    for sub in PANELS[1:]:
        assert getattr(bpy.types, sub).bl_parent_id == "VIEW3D_PT_plyteam"
    props = addon.bl_rna.properties
    for name in ("plybook_path", "cell_path", "plan_path", "video_path"):
        assert props[name].subtype == "FILE_PATH"
    assert {i.identifier for i in props["approach"].enum_items} == {
        "traditional", "simple", "parallel", "optimal"}
    assert {i.identifier for i in props["render_engine"].enum_items} == {"workbench", "cycles"}


def test_settings_survive_save_and_reload(addon, tmp_path):
    addon.plybook_path = str(tmp_path / "book.json")
    addon.approach = "optimal"
    addon.resolution_x = 320
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    s = bpy.context.scene.plyteam
    assert (s.plybook_path, s.approach, s.resolution_x) == (str(tmp_path / "book.json"), "optimal", 320)


def test_panel_facts_show_plan_and_checks(addon):
    from plyteam.plyteam_addon.properties import check_facts, checks_flagged, planner_facts

    assert planner_facts(addon) == [] and check_facts(addon) == []
    from plyteam.operators.jobs import store_checks, store_plan

    doc = {"makespan_s": 812.5, "planner": {"engine": "cp-sat", "status": "feasible", "wall_s": 3.25,
                                            "lower_bound_s": 790.0, "gap": 0.0277},
           "baseline": {"approach": "traditional", "makespan_s": 1300.0, "ratio": 0.625}}
    from pathlib import Path

    store_plan(addon, doc, Path("/tmp/x.plan.json"))
    rows = dict(planner_facts(addon))
    assert rows["Makespan"] == "812.5 s" and rows["Status"] == "feasible"
    assert rows["Lower bound"] == "790.0 s" and rows["Gap"] == "2.8 %" and rows["vs traditional"] == "62 %"
    store_checks(addon, {"summary": {"collisions": 0, "breakaways": 2, "max_deviation_mm": 1.5}},
                 Path("/tmp/x.simulation.json"), None)
    assert checks_flagged(addon) == ["2 breakaways"]
    assert ("max deviation mm", "1.5") in check_facts(addon)
    assert json.loads(addon.checks_json)["summary"]["breakaways"] == 2


def _error_of(op: str) -> str:
    with pytest.raises(RuntimeError) as err:
        getattr(bpy.ops.plyteam, op)()
    return str(err.value)


def test_operators_report_bad_input_as_one_clear_error(addon, tmp_path):
    assert "no plybook chosen" in _error_of("plan")
    addon.plybook_path = str(tmp_path / "missing.json")
    assert f"{tmp_path / 'missing.json'}: no such plybook file" in _error_of("plan_and_simulate")
    (tmp_path / "book.json").write_text("{}")
    addon.plybook_path = str(tmp_path / "book.json")
    addon.approach, addon.engine = "simple", "cp-sat"
    assert "approach simple runs with enhsp" in _error_of("plan")
    # simulate reads <plybook>.<approach>.plan.json when no plan is chosen
    assert f"{tmp_path / 'book.simple.plan.json'}: no such plan file" in _error_of("simulate")
    bad = tmp_path / "old.plan.json"
    bad.write_text(json.dumps({"schema": "plyteam.plan/0", "actions": []}))
    addon.plan_path = str(bad)
    message = _error_of("render")
    assert "schema is 'plyteam.plan/0'" in message and "Traceback" not in message
    assert not list(tmp_path.glob("*.avi"))
