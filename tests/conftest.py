"""Shared test set-up: Blender's user resources in a temp folder, marker skips, scene fixtures.

``BLENDER_USER_RESOURCES`` is set before any test module imports bpy, so no test touches the user's
Blender configuration: a folder of its own for each test process (under the one ``make`` names, if
any), because Blender keeps the extensions' unpacked wheels there and a second Blender resetting to
factory settings (many tests do) removes the wheels of extensions it has not enabled, under the feet of
the test that installed them on the other worker. Tests marked ``bpy`` skip where the bpy module is missing, tests marked ``java``
where no Java 17+ runtime runs (ENHSP needs one).

The one-ply plan of the sample (P08 laid by R1 as planned) is simulated once per session
(:func:`p08_simulated`): the cloth bake is the expensive part of the bpy tests, and several tests
only read what it left behind (the report, the heatmap, the baked scene).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import pytest

_shared = os.environ.get("BLENDER_USER_RESOURCES")
if _shared:
    Path(_shared).mkdir(parents=True, exist_ok=True)
os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="plyteam-bur-", dir=_shared or None)
sys.path.insert(0, str(Path(__file__).resolve().parent))  # the helper modules beside the tests


@cache
def _have_bpy() -> bool:
    try:
        import bpy  # noqa: F401
    except ImportError:
        return False
    return True


@cache
def _have_lpg() -> bool:
    from plyteam.core.planning import lpg_runner

    return lpg_runner.available()


def java_major() -> int:
    """Major version of the ``java`` on PATH, 0 where there is none."""
    java = shutil.which("java")
    if java is None:
        return 0
    out = subprocess.run([java, "-version"], capture_output=True, text=True, timeout=30).stderr
    m = re.search(r'version "(\d+)(?:\.(\d+))?', out)
    if not m:
        return 0
    major = int(m.group(1))
    return int(m.group(2) or 0) if major == 1 else major


def pytest_runtest_setup(item: pytest.Item) -> None:
    if item.get_closest_marker("bpy") and not _have_bpy():
        pytest.skip("needs the bpy module (Blender as a Python module)")
    if item.get_closest_marker("java") and java_major() < 17:
        pytest.skip("needs a Java 17+ runtime for ENHSP")
    if item.get_closest_marker("lpg") and not _have_lpg():
        pytest.skip("needs the up-lpg package (LPG-td; Linux, Python <= 3.12: the LTS lane)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Groups for ``pytest -n 2 --dist loadgroup`` (make test): a file's tests share one worker, so its
    module fixtures are built once; the tests that read the P08 bake share one, so it is baked once."""
    for item in items:
        shared = any(name.startswith("p08_") for name in getattr(item, "fixturenames", ()))
        item.add_marker(pytest.mark.xdist_group("p08" if shared else item.nodeid.split("::")[0]))


@pytest.fixture
def clean_scene():
    """An empty scene from factory settings (what a fresh ``blender -b`` starts with)."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


@pytest.fixture
def addon(clean_scene):
    """The add-on registered on a clean scene, unregistered afterwards; yields the scene's settings."""
    import plyteam

    plyteam.register()
    try:
        yield clean_scene.plyteam
    finally:
        plyteam.unregister()


@pytest.fixture(scope="session")
def p08_plan_file(tmp_path_factory) -> Path:
    """The plan of P08 (a 0.15 m² doubler of the sample) laid by R1 alone, made once; read only."""
    from sim_plans import make_plan

    path = tmp_path_factory.mktemp("p08-plan") / "plan.json"
    make_plan(path, ["P08"], ["R1"])
    return path


@pytest.fixture
def p08_plan(p08_plan_file) -> tuple[Path, dict]:
    """The shared P08 plan file and a fresh copy of its document (a test may change the copy)."""
    return p08_plan_file, json.loads(p08_plan_file.read_text())


@dataclass(frozen=True)
class Simulated:
    """What one ``pipeline.simulate`` of a plan left: the scene description (names, frames), the report
    it returned, and the heatmap and baked .blend it wrote."""

    plan: Path
    info: Any  # plyteam_addon.sim.pipeline.SceneInfo
    report: dict  # its JSON document (SimulationReport.to_json), as written
    heatmap: Path
    blend: Path


@pytest.fixture(scope="session")
def p08_simulated(p08_plan_file, tmp_path_factory) -> Simulated:
    """P08 simulated once per session in few-plies mode (the calibrated cloth) (build, bake, checks, heatmap, baked .blend)."""
    pytest.importorskip("bpy")
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.plyteam_addon.sim import pipeline

    out = tmp_path_factory.mktemp("p08-simulated")
    built = []
    report = pipeline.simulate(
        p08_plan_file,
        options=SimOptions(few_plies=True),
        heatmap=out / "heat.png",
        blend=out / "scene.blend",
        built=built.append,
    )
    return Simulated(p08_plan_file, built[0], report.to_json(), out / "heat.png", out / "scene.blend")


@pytest.fixture
def p08_scene(p08_simulated) -> Any:
    """The baked P08 scene opened afresh from its .blend (other tests replace the scene in between):
    frame changes replay the baked cloth cache, nothing is re-simulated. Returns its ``SceneInfo``."""
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(p08_simulated.blend))
    assert bpy.context.scene.name == p08_simulated.info.scene
    return p08_simulated.info
