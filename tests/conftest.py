"""Shared test set-up: Blender's user resources in a temp folder, marker skips, scene fixtures.

``BLENDER_USER_RESOURCES`` is set before any test module imports bpy, so no test touches the user's
Blender configuration. Tests marked ``bpy`` skip where the bpy module is missing, tests marked ``java``
where no Java 17+ runtime runs (ENHSP needs one).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from functools import cache
from pathlib import Path

import pytest

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="plyteam-bur-"))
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
