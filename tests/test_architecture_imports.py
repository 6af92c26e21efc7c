"""The layering the architecture promises, read from the source (every import, in functions too).

Imports only go down the stages: ``ui`` (registration, properties, operators, panels) ->
``plyteam_addon.sim`` (the bpy scene) -> ``plyteam_addon.render`` -> ``core`` (no bpy; the robots' motion
from a plan, ``core.motion``, is core: the checks, the planners' verify loop and the robot programs read
it without Blender); within the core, ``core.base`` is below everything. No module reaches itself again through others (a cycle hidden by an import inside a function is
still a cycle: the two modules cannot be understood, tested or loaded apart).
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parent.parent
#: package prefix -> layer; the longest prefix wins
LAYERS = {
    "plyteam.core.base": 0,
    "plyteam.core": 1,
    "plyteam.plyteam_addon.render": 2,
    "plyteam.plyteam_addon.sim": 3,
    "plyteam.ui": 4,
}
SKIP = {".venv", ".venv-lts", "tests", "benchmarks", "scripts", "samples", "build", "dist", "wheels"}


def _modules() -> dict[str, Path]:
    out = {}
    for p in ROOT.rglob("*.py"):
        rel = p.relative_to(ROOT)
        if rel.parts[0] in SKIP or rel.parts[0].startswith("."):
            continue
        parts = list(rel.with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(["plyteam", *parts])] = p
    return out


def import_graph() -> nx.DiGraph:
    mods = _modules()
    g = nx.DiGraph()
    g.add_nodes_from(mods)
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    dest = sub if sub in mods else target
                    if dest in mods and dest != name:
                        g.add_edge(name, dest)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in mods and alias.name != name:
                        g.add_edge(name, alias.name)
    return g


def _layer(module: str) -> int | None:
    hits = [p for p in LAYERS if module == p or module.startswith(p + ".")]
    return LAYERS[max(hits, key=len)] if hits else None


def test_the_graph_sees_the_known_edges():
    g = import_graph()  # the checks below would pass on an empty graph: prove it is read
    assert g.has_edge("plyteam.ui.registration", "plyteam.ui.operators")
    assert g.has_edge("plyteam.core.cli.commands.plan", "plyteam.core.planning.run")
    assert g.has_edge("plyteam.plyteam_addon.sim.pipeline", "plyteam.plyteam_addon.render.video")
    assert g.number_of_edges() > 100


def test_every_module_is_in_a_layer():
    assert [
        m for m in import_graph() if m not in ("plyteam", "plyteam.plyteam_addon") and _layer(m) is None
    ] == []


def test_no_module_is_left_at_the_top_of_a_stage_package():
    """The stages are packages: nothing beside ``core/__init__.py``/``__main__.py`` sits flat in core/."""
    flat = sorted(
        p.name for p in (ROOT / "core").glob("*.py") if p.name not in ("__init__.py", "__main__.py")
    )
    assert flat == []
    for pkg in ("plyteam_addon", "ui"):
        assert sorted(p.name for p in (ROOT / pkg).glob("*.py") if p.name != "__init__.py") == (
            [] if pkg == "plyteam_addon" else ["properties.py", "registration.py"]
        )


def test_imports_only_go_down_the_layers():
    g = import_graph()
    up = [(a, b) for a, b in g.edges if None not in (_layer(a), _layer(b)) and _layer(b) > _layer(a)]
    assert up == []


def test_no_import_cycle():
    assert list(nx.simple_cycles(import_graph())) == []
