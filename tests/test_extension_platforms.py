"""Which wheel goes into which platform's extension zip (pure: no download, no bpy)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from packaging.utils import parse_wheel_filename

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
import build_extension as be  # noqa: E402

sys.path.remove(str(ROOT / "scripts"))

PY313, PY311 = be.PYTHONS


def accepts(line: be.PythonLine, platform: str, wheel: str) -> bool:
    return bool(parse_wheel_filename(wheel)[3] & be.supported_tags(line, be.PLATFORM_BY_NAME[platform]))


@pytest.mark.parametrize(
    ("wheel", "platforms"),
    [
        ("fonttools-4.69.1-cp313-cp313-macosx_10_13_universal2.whl", {"macos-arm64", "macos-x64"}),
        ("scipy-1.18.1-cp313-cp313-macosx_12_0_arm64.whl", {"macos-arm64"}),
        ("scipy-1.18.1-cp313-cp313-macosx_15_0_arm64.whl", set()),  # newer than the macOS Blender needs
        ("shapely-2.2.0-cp313-cp313-win_amd64.whl", {"windows-x64"}),
        ("shapely-2.2.0-cp313-cp313-manylinux_2_17_x86_64.manylinux2014_x86_64.whl", {"linux-x64"}),
        ("rtree-1.4.1-py3-none-manylinux_2_5_x86_64.whl", {"linux-x64"}),
        ("trimesh-5.2.5-py3-none-any.whl", {"linux-x64", "windows-x64", "macos-arm64", "macos-x64"}),
    ],
)
def test_a_wheel_goes_to_the_platforms_it_runs_on(wheel, platforms):
    assert {p.blender for p in be.PLATFORMS if accepts(PY313, p.blender, wheel)} == platforms


def test_each_python_line_gets_only_its_own_abi():
    assert accepts(PY313, "linux-x64", "numpy-2.5.5-cp313-cp313-manylinux_2_28_x86_64.whl")
    assert not accepts(PY311, "linux-x64", "numpy-2.5.5-cp313-cp313-manylinux_2_28_x86_64.whl")
    assert accepts(PY311, "windows-x64", "ortools-9.14.6206-cp311-cp311-win_amd64.whl")
    assert accepts(PY311, "linux-x64", "pyarrow-1.0-cp39-abi3-manylinux_2_28_x86_64.whl")  # stable ABI


def test_every_python_line_pins_every_bundled_package():
    for line in be.PYTHONS:
        reqs = dict(be.requirements(line))
        assert {"shapely", "ortools", "unified-planning", "up-enhsp", "jsonschema", "attrs"} <= reqs.keys()
        assert "numpy" not in reqs and "bpy" not in reqs  # Blender's own
    assert dict(be.requirements(PY311))["ortools"] != dict(be.requirements(PY313))["ortools"]  # per lane


def test_an_unknown_platform_is_one_clear_error(tmp_path):
    with pytest.raises(be.BuildError, match="unknown platform linux-arm64"):
        be.build(out_dir=tmp_path, build_dir=tmp_path, samples=False, platforms=["linux-arm64"], quiet=True)


def test_a_dependency_with_a_platform_marker_goes_only_where_it_runs():
    # up-lpg (engine lpg) is declared for Linux x86-64 and Python < 3.13: the cp311 Linux wheels only
    where = {
        (line.abi, p.blender)
        for line in be.PYTHONS
        for p in be.PLATFORMS
        if "up-lpg" in dict(be.requirements(line, p))
    }
    assert where == {("cp311", "linux-x64")}
    env = be.target_environment(PY311, be.PLATFORM_BY_NAME["windows-x64"])
    assert (env["sys_platform"], env["python_version"], env["os_name"]) == ("win32", "3.11", "nt")
