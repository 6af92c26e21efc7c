"""core/ (the robots' motion in core/motion/ too) is pure Python: no module under them imports bpy, and importing all
of them loads no bpy."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "core"
#: the pure packages: the core, with the motion the Blender layer is built from (core/motion)
PURE = (CORE,)


def _pure_files() -> list[Path]:
    return sorted(p for d in PURE for p in d.rglob("*.py"))


def test_no_core_module_imports_bpy():
    offenders = []
    for path in _pure_files():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif (
                isinstance(node, ast.Call)
                and getattr(node.func, "attr", getattr(node.func, "id", ""))
                in ("import_module", "__import__")
                and node.args
                and isinstance(node.args[0], ast.Constant)
            ):
                names = [str(node.args[0].value)]
            if any(n == "bpy" or n.startswith(("bpy.", "bmesh", "mathutils")) for n in names):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []
    assert all(len(list(d.rglob("*.py"))) > 4 for d in PURE)  # the scan saw the packages


def test_importing_every_core_module_loads_no_bpy():
    mods = sorted(
        "plyteam." + ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        for p in _pure_files()
        if p.name != "__main__.py"
    )
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}:\n    importlib.import_module(m)\n"
        "bad = [m for m in sys.modules if m == 'bpy' or m.startswith(('bpy.', 'bmesh', 'mathutils'))]\n"
        "print(len(sys.modules)); assert not bad, bad\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
