"""The add-on registers and unregisters cleanly; the panel's facts and the operators' error reports."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import plyteam  # noqa: E402
from plyteam.ui import registration  # noqa: E402

pytestmark = pytest.mark.bpy

OPERATORS = ("plan", "simulate", "plan_and_simulate", "render", "load_simulated", "export")
PANELS = ("VIEW3D_PT_plyteam", "VIEW3D_PT_plyteam_render", "VIEW3D_PT_plyteam_results")


def _operator_registered(name: str) -> bool:
    try:
        getattr(bpy.ops.plyteam, name).get_rna_type()
    except KeyError:
        return False
    return True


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
        f"plyteam.{op}" for op in OPERATORS
    }
    panel = bpy.types.VIEW3D_PT_plyteam
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_category, panel.bl_label) == (
        "VIEW_3D",
        "UI",
        "PlyTeam",
        "PlyTeam",
    )
    for sub in PANELS[1:]:
        assert getattr(bpy.types, sub).bl_parent_id == "VIEW3D_PT_plyteam"
    props = addon.bl_rna.properties
    for name in ("plybook_path", "cell_path", "plan_path", "video_path"):
        assert props[name].subtype == "FILE_PATH"
    assert {i.identifier for i in props["approach"].enum_items} == {
        "traditional",
        "simple",
        "parallel",
        "optimal",
    }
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


def _plan(makespan_s: float, planner, **kw):
    """A plan with no actions: only the facts the panel shows."""
    from plyteam.core.model.plan import SCHEMA_ID, Plan

    return Plan(SCHEMA_ID, "optimal", makespan_s, ("R1",), ("P1",), (), (), planner, **kw)


def _report(plies, collisions=(), flagged=()):
    """A whole simulation report (what ``store_checks`` keeps): ``plies`` as (id, deviation max mm,
    breakaway reason or None)."""
    from plyteam.core.inputs.cell import Acceptance
    from plyteam.core.model import report as rp

    def ply(ply_id, dev_max, breakaway):
        return rp.PlyResult(
            ply_id, 0.5, dev_max, None, None, 30, 10.0, 12.0, 0.001, 0.002, breakaway is not None, 0.0, 0,
            rp.PlyFrames(2, 20, 30), False, reasons=() if breakaway is None else (breakaway,),
        )  # fmt: skip

    return rp.SimulationReport(
        "/tmp/x.plan.json", (1, 40), 6, 10.0, 20, {"R1": 0.01}, Acceptance(),
        tuple(ply(*p) for p in plies), tuple(collisions), (), (), tuple(flagged),
    )  # fmt: skip


def test_panel_facts_show_plan_and_checks(addon):
    from plyteam.ui.properties import check_facts, checks_flagged, planner_facts

    assert planner_facts(addon) == [] and check_facts(addon) == []
    from plyteam.core.model.plan import Baseline, Planner
    from plyteam.ui.operators.jobs import store_checks, store_plan

    doc = _plan(
        812.5,
        Planner("cp-sat", "feasible", 3.25, {"lower_bound_s": 790.0, "gap": 0.0277}),
        baseline=Baseline("traditional", 1300.0, 0.625),
    )
    store_plan(addon, doc, Path("/tmp/x.plan.json"))
    rows = dict(planner_facts(addon))
    assert rows["Makespan"] == "812.5 s" and rows["Status"] == "feasible"
    assert rows["Lower bound"] == "790.0 s" and rows["Gap"] == "2.8 %" and rows["vs traditional"] == "62 %"
    pulled = "breakaway: pads pulled 3.0% apart > 2% (grippers too far apart?)"
    store_checks(
        addon,
        _report(
            [("P1", 1.5, pulled), ("P2", 0.75, pulled), ("P3", 1.25, None)],
            flagged=[f"ply P1: {pulled}", f"ply P2: {pulled}"],
        ),
        Path("/tmp/x.simulation.json"),
        None,
    )
    assert checks_flagged(addon) == [f"ply P1: {pulled}", f"ply P2: {pulled}"]
    # by hand: the largest of 1.5, 0.75, 1.25; two of three plies broke away, none collided
    facts = check_facts(addon)
    assert ("deviation max mm", "1.5") in facts
    assert ("breakaways", "2") in facts and ("collisions", "0") in facts and ("plies failed", "2") in facts
    assert json.loads(addon.checks_json)["summary"]["breakaways"] == 2


def test_the_panel_names_stored_checks_that_are_not_a_whole_report(addon):
    """A .blend saved by an older add-on kept a partial document: one line says so, no facts are made up."""
    from plyteam.ui.properties import check_facts, checks_flagged

    addon.has_checks = True
    addon.checks_json = json.dumps({"summary": {"collisions": 0, "breakaways": 2}})
    (line,) = checks_flagged(addon)
    assert line.startswith("the stored simulation checks: schema is None") and line.endswith(
        "run Simulate again"
    )
    assert check_facts(addon) == []
    addon.checks_json = "{not json"
    (line,) = checks_flagged(addon)
    assert line.startswith("the stored simulation checks are not JSON")


def _error_of(op: str) -> str:
    with pytest.raises(RuntimeError) as err:
        getattr(bpy.ops.plyteam, op)()
    return str(err.value)


def test_operators_report_bad_input_as_one_clear_error(addon, tmp_path):
    from plyteam.ui.properties import SAMPLE_PLYBOOK

    assert addon.plybook_path == str(SAMPLE_PLYBOOK) and SAMPLE_PLYBOOK.is_file()  # starts on the sample
    addon.plybook_path = ""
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


class _Layout:
    """Records what a panel draws. bpy has no UILayout without a window, so this stands in for one to
    check that every drawn property exists on the settings and every button names a registered operator."""

    def __init__(self, log: list) -> None:
        self.log = log
        self.use_property_split = self.use_property_decorate = self.active = self.enabled = True

    def _child(self, *args, **kwargs) -> _Layout:
        return _Layout(self.log)

    column = row = box = split = _child

    def prop(self, data, name: str, **kwargs) -> None:
        self.log.append(("prop", data, name))

    def operator(self, idname: str, **kwargs) -> None:
        self.log.append(("operator", idname))

    def label(self, text: str = "", **kwargs) -> None:
        self.log.append(("label", text))


def _draw(panel_name: str) -> list:
    log: list = []
    panel = getattr(bpy.types, panel_name)
    stand_in = type("Drawn", (), {"layout": _Layout(log)})()
    panel.draw(stand_in, bpy.context)
    return log


def test_panels_draw_existing_properties_and_registered_operators(addon):

    from plyteam.ui.operators.jobs import store_checks, store_plan

    main = _draw("VIEW3D_PT_plyteam")
    assert [e[1] for e in main if e[0] == "operator"] == [f"plyteam.{op}" for op in OPERATORS]
    assert all(_operator_registered(e[1].split(".")[1]) for e in main if e[0] == "operator")
    drawn = [e[2] for e in main + _draw("VIEW3D_PT_plyteam_render") if e[0] == "prop"]
    assert set(drawn) <= set(addon.bl_rna.properties.keys())
    assert {
        "plybook_path",
        "cell_path",
        "approach",
        "engine",
        "time_limit_s",
        "render_engine",
        "resolution_x",
        "resolution_y",
        "fps",
        "time_scale",
        "samples",
        "video_path",
    } <= set(drawn)
    assert ("label", "No plan yet: press Plan") in _draw("VIEW3D_PT_plyteam_results")
    from plyteam.core.model.plan import Planner

    store_plan(addon, _plan(70.0, Planner("enhsp", "satisficing", 1.0)), Path("/tmp/p.plan.json"))
    from plyteam.core.model.report import Collision

    store_checks(
        addon,
        _report(
            [("P1", 1.0, None), ("P2", 2.0, None)],
            [Collision(("R1", "R2"), (0.67, 1.33), ("A6/A6",), (5, 9))],
            ["collision R1 / R2 frames 5-9"],
        ),
        Path("/tmp/simulation.json"),
        None,
    )
    labels = [e[1] for e in _draw("VIEW3D_PT_plyteam_results") if e[0] == "label"]
    assert "Plan: p.plan.json" in labels and "70.0 s" in labels and "satisficing" in labels
    assert "Simulation flagged: 1 problem" in labels and "collision R1 / R2 frames 5-9" in labels
    assert "Report: simulation.json" in labels


def test_without_java_the_add_on_says_so_and_cp_sat_still_plans(addon, tmp_path, monkeypatch):
    from plyteam.ui.properties import java_note

    monkeypatch.setenv("PATH", str(tmp_path))  # no java anywhere on PATH
    book = Path(__file__).resolve().parent / "data" / "addon_three_plies" / "plybook.json"
    addon.plybook_path, addon.plan_path = str(book), str(tmp_path / "plan.json")
    # not about safety: no motion check loop after the plan (test_addon_operators' verify test runs it)
    addon.verify = False
    addon.approach = "parallel"
    assert "ENHSP needs Java 17+" in java_note("parallel")
    assert "no Java runtime" in _error_of("plan") and not (tmp_path / "plan.json").exists()
    assert java_note("optimal") is None and java_note("traditional") is None
    addon.approach = "optimal"
    assert bpy.ops.plyteam.plan() == {"FINISHED"}
    assert json.loads((tmp_path / "plan.json").read_text())["planner"]["engine"] == "cp-sat"
    monkeypatch.setenv("PATH", os.defpath)
    assert java_note("parallel", which=lambda name: "/usr/bin/java") is None
