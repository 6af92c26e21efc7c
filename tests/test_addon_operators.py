"""Each ``plyteam.*`` operator runs headless on a three-ply plybook, from a clean scene."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="plyteam-bur-"))

import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import plyteam  # noqa: E402
from plyteam.core.errors import InputError  # noqa: E402
from plyteam.core.plan import load_plan  # noqa: E402
from plyteam.operators import jobs  # noqa: E402
from plyteam.operators.background import BackgroundCall  # noqa: E402

pytestmark = pytest.mark.bpy

BOOK = Path(__file__).resolve().parent / "data" / "addon_three_plies" / "plybook.json"


@pytest.fixture
def settings(tmp_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    plyteam.register()
    s = bpy.context.scene.plyteam
    s.plybook_path = str(BOOK)
    s.plan_path = str(tmp_path / "plan.json")
    s.video_path = str(tmp_path / "video.avi")
    try:
        yield s
    finally:
        plyteam.unregister()


def test_plan_operator_writes_a_valid_plan_and_shows_its_facts(settings, tmp_path):
    settings.approach = "traditional"
    assert bpy.ops.plyteam.plan() == {"FINISHED"}
    doc = load_plan(tmp_path / "plan.json")  # schema-checked
    assert doc["approach"] == "traditional" and sorted(doc["plies"]) == ["C1", "C2", "C3"]
    assert settings.has_plan and settings.makespan_s == pytest.approx(doc["makespan_s"])
    assert settings.planner_status == doc["planner"]["status"]
    assert Path(settings.last_plan_path) == tmp_path / "plan.json"
    assert not list(tmp_path.glob(".plan.json*"))  # no temp file left behind


def test_default_plan_path_sits_beside_the_plybook(settings):
    settings.plan_path = ""
    settings.approach = "optimal"
    assert jobs.plan_path(settings) == BOOK.with_name("plybook.optimal.plan.json")


def test_background_call_plans_in_a_worker_thread(settings, tmp_path):
    settings.approach = "optimal"
    settings.time_limit_s = 10
    req = jobs.plan_request(settings)
    assert req.engine == "cp-sat"
    call = BackgroundCall(jobs.execute_plan, req)
    assert call.wait(120)
    doc = call.result()
    assert doc["approach"] == "optimal" and load_plan(req.out)["makespan_s"] == doc["makespan_s"]
    failing = BackgroundCall(jobs.execute_plan, jobs.PlanRequest(
        tmp_path / "none.json", None, "traditional", "none", 5.0, tmp_path / "p.json"))
    assert failing.wait(60)
    with pytest.raises(InputError, match="none.json"):
        failing.result()
