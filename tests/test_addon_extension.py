"""The built linux-x64 extension .zip validates, bundles its wheels, installs into a repository and registers.

The .zip (wheels for both supported Pythons) is built once per session into a temp dir, with this lane's
bpy; the wheels are cached in ``build/wheels`` (the first run downloads them with pip, later runs reuse
them). Runs in both Blender lanes (``make test`` and ``make test-lts``).
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest  # noqa: E402
from packaging.utils import parse_wheel_filename  # noqa: E402

bpy = pytest.importorskip("bpy")

pytestmark = pytest.mark.bpy

ROOT = Path(__file__).resolve().parent.parent
BOOK = ROOT / "tests" / "data" / "addon_three_plies" / "plybook.json"
sys.path.insert(0, str(ROOT / "scripts"))
import build_extension  # noqa: E402

sys.path.remove(str(ROOT / "scripts"))


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    staging = tmp_path_factory.mktemp("build")
    wheels = ROOT / "build" / "wheels"  # the cache `make extension` uses too
    wheels.mkdir(parents=True, exist_ok=True)
    (staging / "wheels").symlink_to(wheels, target_is_directory=True)
    zips = build_extension.build(
        out_dir=out, build_dir=staging, samples=True, platforms=["linux-x64"], quiet=True
    )
    assert [z.name for z in zips] == ["plyteam-0.1.0-linux-x64.zip"]
    return zips[0]


def test_zip_validates_and_bundles_every_wheel_it_lists(extension_zip):
    cli = build_extension.extension_cli()
    run = subprocess.run(
        [sys.executable, str(cli), "validate", str(extension_zip)], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stdout + run.stderr
    with zipfile.ZipFile(extension_zip) as z:
        names = set(z.namelist())
        manifest = tomllib.loads(z.read("blender_manifest.toml").decode())
    listed = [w.removeprefix("./") for w in manifest["wheels"]]
    assert listed and all(w in names for w in listed)
    assert manifest["platforms"] == ["linux-x64"]
    bundled = {build_extension.canonical(Path(w).name.split("-")[0]) for w in listed}
    assert {"shapely", "trimesh", "unified-planning", "up-enhsp", "jsonschema", "ortools"} <= bundled
    assert "numpy" not in bundled and "bpy" not in bundled  # Blender ships numpy itself
    linux = build_extension.PLATFORM_BY_NAME["linux-x64"]
    accepted = {line.abi: build_extension.supported_tags(line, linux) for line in build_extension.PYTHONS}
    for w in listed:  # every wheel runs on linux x86_64 under one of the supported Pythons
        tags = parse_wheel_filename(Path(w).name)[3]
        assert any(tags & ok for ok in accepted.values()), w
    for line in build_extension.PYTHONS:  # and each Python gets every package it needs there
        have = {
            build_extension.canonical(parse_wheel_filename(Path(w).name)[0])
            for w in listed
            if parse_wheel_filename(Path(w).name)[3] & accepted[line.abi]
        }
        wanted = {name for name, _ in build_extension.requirements(line, linux)}
        assert have == wanted, (line.abi, wanted ^ have)
    assert {
        "__init__.py",
        "ui/operators/__init__.py",
        "ui/panels/__init__.py",
        "ui/registration.py",
        "core/model/schemas/plan.schema.json",
        "samples/semicylinder/plybook.json",
    } <= names
    assert not any("__pycache__" in n or n.startswith(("tests/", ".venv/")) for n in names)


def test_wheels_are_reused_on_a_second_build(extension_zip):
    cache = ROOT / "build" / "wheels"
    before = {p.name: p.stat().st_mtime_ns for p in cache.glob("*.whl")}
    linux = build_extension.PLATFORM_BY_NAME["linux-x64"]
    for line in build_extension.PYTHONS:
        again = build_extension.fetch_wheels(
            build_extension.requirements(line), cache, line, linux, quiet=True
        )
        assert {p.name: p.stat().st_mtime_ns for p in again} == {p.name: before[p.name] for p in again}


def test_zip_installs_as_an_extension_and_registers(extension_zip, tmp_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    repos = bpy.context.preferences.extensions.repos
    repo = repos.new(
        name="plyteam test", module="plyteam_test", custom_directory=str(tmp_path / "repo"), source="USER"
    )
    module = "bl_ext.plyteam_test.plyteam"
    try:
        result = bpy.ops.extensions.package_install_files(
            filepath=str(extension_zip), repo="plyteam_test", enable_on_install=True
        )
        assert result == {"FINISHED"}
        assert (tmp_path / "repo" / "plyteam" / "blender_manifest.toml").is_file()
        assert module in bpy.context.preferences.addons
        assert bpy.types.VIEW3D_PT_plyteam.__module__.startswith(module)
        assert bpy.types.PLYTEAM_OT_plan.__module__ == f"{module}.ui.operators.plan"
        s = bpy.context.scene.plyteam
        assert s.approach == "parallel"
        assert (
            Path(s.plybook_path)
            == tmp_path / "repo" / "plyteam" / "samples" / "semicylinder" / "plybook.json"
        )
        assert Path(s.plybook_path).is_file()  # the bundled sample
        s.plybook_path, s.plan_path, s.approach = str(BOOK), str(tmp_path / "plan.json"), "traditional"
        assert bpy.ops.plyteam.plan() == {"FINISHED"}  # the installed operator, end to end
        assert s.has_plan and (tmp_path / "plan.json").is_file()
        site = (
            Path(bpy.utils.user_resource("EXTENSIONS"))
            / ".local"
            / "lib"
            / "python{}.{}".format(*sys.version_info[:2])
            / "site-packages"
        )
        assert (site / "shapely").is_dir() and (site / "up_enhsp").is_dir()  # wheels were unpacked
        _imports_with_only_the_bundled_wheels(tmp_path / "repo", site)
        bpy.ops.preferences.addon_disable(module=module)
        assert not hasattr(bpy.types, "VIEW3D_PT_plyteam") and not hasattr(bpy.types.Scene, "plyteam")
        index = list(repos).index(repo)
        assert bpy.ops.extensions.package_uninstall(repo_index=index, pkg_id="plyteam") == {"FINISHED"}
        assert not (tmp_path / "repo" / "plyteam").exists()
    finally:
        if module in bpy.context.preferences.addons:
            bpy.ops.preferences.addon_disable(module=module)
        repos.remove(repo)


def _imports_with_only_the_bundled_wheels(repo: Path, site: Path) -> None:
    """The installed extension's core plans (UP + ENHSP) on Blender's numpy plus the unpacked wheels only."""
    import numpy

    only_numpy = repo.parent / "numpy-only"
    only_numpy.mkdir()
    (only_numpy / "numpy").symlink_to(Path(numpy.__file__).parent, target_is_directory=True)
    libs = Path(numpy.__file__).parent.with_name("numpy.libs")
    if libs.is_dir():
        (only_numpy / "numpy.libs").symlink_to(libs, target_is_directory=True)
    code = f"""
import sys
sys.path[:0] = [{str(only_numpy)!r}, {str(site)!r}, {str(repo)!r}]
import shapely, trimesh, jsonschema, scipy, networkx, matplotlib, unified_planning, up_enhsp
from ortools.sat.python import cp_model
import plyteam.core.model.plan, plyteam.core.inputs.plybook, plyteam.core.planning.cpsat, plyteam.core.planning.enhsp_models
for m in (shapely, trimesh, jsonschema, scipy, networkx, matplotlib, unified_planning, up_enhsp, cp_model):
    assert m.__file__.startswith({str(site)!r}), m.__file__
assert plyteam.__file__.startswith({str(repo)!r}), plyteam.__file__
from plyteam.core.planning.run import plan_plybook
doc = plan_plybook({str(BOOK)!r}, approach="parallel", engine="enhsp", time_limit_s=60,
                   out={str(repo.parent / "plan.json")!r})
assert doc["planner"]["engine"] == "enhsp" and len(doc["plies"]) == 3, doc["planner"]
print("bundle ok")
"""
    run = subprocess.run([sys.executable, "-I", "-S", "-c", code], capture_output=True, text=True)
    assert run.returncode == 0 and "bundle ok" in run.stdout, run.stderr[-2000:]


def test_a_pin_without_a_wheel_is_one_clear_error(tmp_path):
    with pytest.raises(build_extension.BuildError, match=r"wheel of shapely==0\.0\.1"):
        build_extension.fetch_wheels(
            [("shapely", "0.0.1")],
            tmp_path / "wheels",
            build_extension.PYTHONS[0],
            build_extension.PLATFORM_BY_NAME["linux-x64"],
            quiet=True,
        )
    assert not list((tmp_path / "wheels").glob("*"))
