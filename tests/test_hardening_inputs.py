"""Hostile plybooks, cells and paths: each is refused in ONE line naming the file, exit 2, nothing written.

Every case is a real file on disk fed to ``plyteam analyze`` in-process; the classes are those measured in
issue 12 (NaN/Infinity, non-UTF-8, huge and beyond-int64 integers, deep nesting, NUL and over-long paths,
wrong types, degenerate and oversized outlines, paths escaping the plybook's folder, devices and FIFOs).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from analysis_helpers import rect_ply, write_book
from plyteam.core.cli.main import main


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(code: int, err: str, *needles: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1, f"expected one line, got: {err!r}"
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], f"{n!r} not in {lines[0]!r}"


def book(tmp_path: Path, plies: list[dict] | None = None, **extra) -> Path:
    return write_book(tmp_path / "b", plies or [rect_ply("A", 1, 500, -200, 400, 300)], **extra)


def edit(path: Path, fn) -> Path:
    doc = json.loads(path.read_text())
    fn(doc)
    path.write_text(json.dumps(doc))
    return path


def raw(path: Path, old: str, new: str) -> Path:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


def analyze(tmp_path: Path, plybook: Path, capsys, *extra: str) -> tuple[int, str, str, Path]:
    out = tmp_path / "out" / "analysis.json"
    code, stdout, err = run_cli(["analyze", plybook, "--out", out, "--quiet", *extra], capsys)
    return code, stdout, err, out


PLYBOOK_CASES = {
    "NaN weight": (
        lambda p: raw(p, '"areal_weight_gsm": 268', '"areal_weight_gsm": NaN'),
        "NaN is not a number",
    ),
    "Infinity thickness": (lambda p: raw(p, '"thickness_mm": 0.25', '"thickness_mm": Infinity'), "Infinity"),
    "1e999 thickness": (
        lambda p: raw(p, '"thickness_mm": 0.25', '"thickness_mm": 1e999'),
        "out of the range",
    ),
    "huge integer": (lambda p: raw(p, '"sequence": 1', '"sequence": ' + "9" * 5000), "beyond 64 bits"),
    "beyond int64": (lambda p: raw(p, '"sequence": 1', f'"sequence": {2**64}'), "beyond 64 bits"),
    "deep nesting": (
        lambda p: raw(p, '"plies": [', '"junk": ' + "[" * 5000 + "]" * 5000 + ', "plies": ['),
        "nested deeper",
    ),
    "moderate nesting": (
        lambda p: raw(p, '"plies": [', '"junk": ' + "[" * 100 + "]" * 100 + ', "plies": ['),
        "nested deeper than 64",
    ),
    "not UTF-8": (
        lambda p: p.write_bytes(p.read_bytes().replace(b'"name": "b"', b'"name": "\xff\xfe"')),
        "not UTF-8",
    ),
    "lone surrogate": (lambda p: raw(p, '"id": "A"', '"id": "\\ud800"'), "surrogate"),
    "units a list": (lambda p: edit(p, lambda d: d.update(units=["mm"])), "unknown units ['mm']"),
    "materials entry a list": (
        lambda p: edit(p, lambda d: d.update(materials={"m": [1]}) or d["plies"][0].update(material="m")),
        "material m: must be an object",
    ),
    "gsm a string": (
        lambda p: edit(p, lambda d: d["plies"][0]["material"].update(areal_weight_gsm="268")),
        "'areal_weight_gsm' must be a number in 0..10000 g/m2",
    ),
    "negative thickness": (lambda p: edit(p, lambda d: d["plies"][0].update(thickness_mm=-1)), "0..50 mm"),
    "mapping x a string": (
        lambda p: edit(p, lambda d: d["plies"][0]["mapping"].update(x_mm="left")),
        "'x_mm'",
    ),
    "mapping angle NaN-ish": (
        lambda p: edit(p, lambda d: d["plies"][0]["mapping"].update(angle_deg=1e300)),
        "'angle_deg' must be a number in -360..360 deg",
    ),
    "tool origin a string": (
        lambda p: edit(p, lambda d: d["tool"]["shape"].update(origin_mm="0,0,0")),
        "'origin_mm' must be 3 numbers",
    ),
    "tool origin null": (
        lambda p: edit(p, lambda d: d["tool"]["shape"].update(origin_mm=None)),
        "'origin_mm'",
    ),
    "tool 1e9 mm long": (
        lambda p: edit(p, lambda d: d["tool"]["shape"].update(length_mm=1e9)),
        "'length_mm' must be a number in 1..100000 mm",
    ),
    "mesh_vertices null": (
        lambda p: edit(p, lambda d: d["plies"][0].update(mesh_vertices=None)),
        "mesh_vertices",
    ),
    "mesh_vertices Infinity": (
        lambda p: raw(p, '"mesh_vertices": 300', '"mesh_vertices": Infinity'),
        "Infinity",
    ),
    "mesh_vertices a string": (
        lambda p: edit(p, lambda d: d["plies"][0].update(mesh_vertices="600")),
        "'mesh_vertices' must be an integer in 16..20000",
    ),
    "mesh_vertices 1e9": (
        lambda p: edit(p, lambda d: d["plies"][0].update(mesh_vertices=10**9)),
        "16..20000",
    ),
    "id with a newline": (lambda p: edit(p, lambda d: d["plies"][0].update(id="A\nB")), "printable string"),
    "id too long": (lambda p: edit(p, lambda d: d["plies"][0].update(id="A" * 500)), "1..64 characters"),
    "id a number": (lambda p: edit(p, lambda d: d["plies"][0].update(id=7)), "plies[0]: 'id' must be"),
    "tiny outline": (
        lambda p: edit(p, lambda d: d["plies"][0].update(outline=[[0, 0], [0.004, 0], [0, 0.004]])),
        "ply A: outline",
    ),
    "outline points strings": (
        lambda p: edit(p, lambda d: d["plies"][0].update(outline=[["a", 0], [1, 1], [0, 1]])),
        "[u, v] points",
    ),
    "outline 1e7 across": (
        lambda p: edit(p, lambda d: d["plies"][0].update(outline=[[0, 0], [1e7, 0], [1e7, 1e7], [0, 1e7]])),
        "beyond 100000 mm",
    ),
    "units m on an mm outline": (lambda p: edit(p, lambda d: d.update(units="m")), "beyond 100000 mm"),
    "outline of 200k points": (
        lambda p: edit(
            p,
            lambda d: d["plies"][0].update(
                outline=[[0, 0], *[[i * 0.002, 300] for i in range(200_000)], [400, 0]]
            ),
        ),
        "3..10000",
    ),
    "ply wider than the tool": (
        lambda p: edit(
            p, lambda d: d["plies"][0].update(outline=[[0, 0], [90_000, 0], [90_000, 300], [0, 300]])
        ),
        "more than twice the tool's extent",
    ),
    "stacking a list": (
        lambda p: edit(p, lambda d: d.update(stacking=["offset"])),
        "'stacking' must be one of",
    ),
    "plies an object": (lambda p: edit(p, lambda d: d.update(plies={"A": 1})), "'plies' must be a list"),
    "cell /dev/zero": (
        lambda p: edit(p, lambda d: d.update(cell="/dev/zero")),
        "outside the plybook's folder",
    ),
    "cell /etc/passwd": (
        lambda p: edit(p, lambda d: d.update(cell="/etc/passwd")),
        "outside the plybook's folder",
    ),
    "cell a number": (
        lambda p: edit(p, lambda d: d.update(cell=3)),
        "'cell' must be a non-empty path string",
    ),
    "mesh ../../../x.obj": (
        lambda p: edit(p, lambda d: d["plies"][0].update(mesh="../../../x.obj")),
        "outside the plybook's folder",
    ),
    "mesh absolute": (lambda p: edit(p, lambda d: d["plies"][0].update(mesh="/etc/passwd")), "--allow-path"),
    "mesh NUL byte": (lambda p: edit(p, lambda d: d["plies"][0].update(mesh="a\u0000.obj")), "NUL byte"),
    "mesh name too long": (
        lambda p: edit(p, lambda d: d["plies"][0].update(mesh="a" * 300 + ".obj")),
        "too long",
    ),
    "tool mesh a list": (lambda p: edit(p, lambda d: d["tool"].update(mesh=["t.obj"])), "'mesh' must be"),
}


@pytest.mark.parametrize("case", list(PLYBOOK_CASES))
def test_hostile_plybook_is_one_line_exit_2_and_no_output(tmp_path, capsys, case):
    mutate, message = PLYBOOK_CASES[case]
    path = book(tmp_path)
    mutate(path)
    code, _out, err, out = analyze(tmp_path, path, capsys)
    assert_refused(code, err, "plyteam analyze: error:", message)
    assert not out.exists()
    assert not out.parent.exists() or not list(out.parent.iterdir())  # no temporary left either


def test_the_unmutated_book_of_these_tests_is_accepted(tmp_path, capsys):
    code, _out, err, out = analyze(tmp_path, book(tmp_path), capsys)
    assert code == 0, err
    assert json.loads(out.read_text())["plies"][0]["id"] == "A"


def test_symlinked_mesh_to_outside_is_refused_but_allowed_with_allow_path(tmp_path, capsys):
    import trimesh

    outside = tmp_path / "elsewhere"
    outside.mkdir()
    trimesh.creation.box((100, 100, 100)).export(outside / "tool.obj")
    path = book(tmp_path)
    (path.parent / "tool.obj").symlink_to(outside / "tool.obj")
    edit(path, lambda d: d.update(tool={"mesh": "tool.obj"}))
    code, _o, err, _out = analyze(tmp_path, path, capsys)
    assert_refused(code, err, "'mesh' 'tool.obj' resolves to", str(outside / "tool.obj"), "--allow-path")
    code, _o, err, _out = analyze(tmp_path, path, capsys, "--allow-path", outside)
    assert (
        "outside the plybook's folder" not in err
    )  # past the path rule (the box then fails on its own terms)


def test_symlink_to_etc_passwd_is_refused(tmp_path, capsys):
    path = book(tmp_path)
    (path.parent / "cell.json").unlink()
    (path.parent / "cell.json").symlink_to("/etc/passwd")
    edit(path, lambda d: d.update(cell="cell.json"))
    code, _o, err, _out = analyze(tmp_path, path, capsys)
    assert_refused(code, err, "resolves to /etc/passwd")


@pytest.mark.parametrize("kind", ["fifo", "folder", "device", "big"])
def test_plybook_that_is_no_regular_file_or_too_big(tmp_path, capsys, kind):
    target = tmp_path / "plybook.json"
    if kind == "fifo":
        os.mkfifo(target)
        needle = "not a regular file"
    elif kind == "folder":
        target.mkdir()
        needle = "is a folder"
    elif kind == "device":
        target = Path("/dev/zero")
        needle = "not a regular file"
    else:
        with open(target, "wb") as fh:
            fh.write(b'{"a": "' + b"x" * (11 * 1024 * 1024) + b'"}')
        needle = "over the limit of 10 MB"
    code, _o, err, out = analyze(tmp_path, target, capsys)
    assert_refused(code, err, needle)
    assert not out.exists()


def test_nul_and_overlong_command_line_paths(tmp_path, capsys):
    code, _o, err, _out = analyze(tmp_path, Path(str(tmp_path / "a") + "\x00b.json"), capsys)
    assert_refused(code, err, "NUL byte")
    code, _o, err, _out = analyze(tmp_path, tmp_path / ("x" * 400 + ".json"), capsys)
    assert_refused(code, err, "too long")


CELL_CASES = {
    "grippers an object": (
        lambda c: c["robots"][0].update(grippers={"id": "G"}),
        "'grippers' must be a list",
    ),
    "gripper type a list": (
        lambda c: c["robots"][0]["grippers"][0].update(type=["snake"]),
        "unknown type ['snake']",
    ),
    "gripper types a list": (lambda c: c.update(gripper_types=[1]), "'gripper_types' must be an object"),
    "robot id a number": (lambda c: c["robots"][0].update(id=1), "robots[0]: 'id' must be"),
    "arm speed 5e-324": (
        lambda c: c["robots"][0].update(arm_speed_mm_s=5e-324),
        "'arm_speed_mm_s' must be a number in 1",
    ),
    "timing 1e300": (
        lambda c: c["timing"].update(approach_s=1e300),
        "'approach_s' must be a number in 0..3600 s",
    ),
    "origin with a string": (
        lambda c: c["robots"][0]["axis"].update(origin_mm=[0, "a", 0]),
        "'origin_mm' must be 3",
    ),
    "beyond int64": (lambda c: c["robots"][0].update(reach_mm=2**70), None),
    "coverage 7": (
        lambda c: c["gripper_types"]["snake"].update(min_coverage=7),
        "'min_coverage' must be a number in 0..1",
    ),
    "vacuum a string": (
        lambda c: c["gripper_types"]["snake"].update(vacuum="yes"),
        "'vacuum' must be true or false",
    ),
    "table size zero": (lambda c: c["table"].update(size_mm=[0, 100]), "'size_mm'"),
    "gripper 1e-300 mm wide": (
        lambda c: c["gripper_types"]["snake"].update(width_mm=1e-300),
        "'width_mm' must be a number in 1..10000 mm",
    ),
}


@pytest.mark.parametrize("case", list(CELL_CASES))
def test_hostile_cell_is_one_line_exit_2(tmp_path, capsys, case):
    mutate, message = CELL_CASES[case]
    path = book(tmp_path)
    cell = path.parent / "cell.json"
    if case == "beyond int64":
        raw(cell, '"reach_mm": 2900.0', f'"reach_mm": {2**70}')
        message = "beyond 64 bits"
    else:
        edit(cell, mutate)
    code, _o, err, out = analyze(tmp_path, path, capsys)
    assert_refused(code, err, f"cell {cell}", message)
    assert not out.exists()


def test_concave_single_gripper_ply_is_analysed(tmp_path, capsys):
    """A small U whose rectangle centre is off the ply: the single gripper goes to the pole of inaccessibility."""
    u = {
        "id": "U",
        "sequence": 1,
        "material": {"name": "m"},
        "thickness_mm": 0.25,
        "outline": [[0, 0], [400, 0], [400, 400], [300, 400], [300, 100], [100, 100], [100, 400], [0, 400]],
        "mapping": {"type": "cylinder", "x_mm": 500, "arc_mm": -200},
        "mesh_vertices": 300,
    }
    code, _o, err, out = analyze(tmp_path, book(tmp_path, [u]), capsys)
    assert code == 0, err
    ply = json.loads(out.read_text())["plies"][0]
    assert ply["id"] == "U"


def test_too_many_plies_or_vertices_are_refused_before_meshing(tmp_path, capsys):
    path = book(tmp_path, [rect_ply(f"P{i}", i + 1, 500, -200, 400, 300) for i in range(501)])
    code, _o, err, _out = analyze(tmp_path, path, capsys)
    assert_refused(code, err, "'plies' must be a list of 1..500 entries")
    path = book(tmp_path, [rect_ply(f"P{i}", i + 1, 500, -200, 400, 300, n=20_000) for i in range(21)])
    code, _o, err, _out = analyze(tmp_path, path, capsys)
    assert_refused(code, err, "ask for 420000 mesh vertices in all, over the limit of 400000")


def test_an_outline_denser_than_the_mesh_is_simplified_to_its_resolution(tmp_path, capsys):
    """A 10,000-point circle meshes like a coarse one: bounded work, the area within the sagitta tolerance."""
    import numpy as np
    from plyteam.core.inputs.plybook import load_plybook

    t = np.linspace(0, 2 * np.pi, 10_000, endpoint=False)
    ply = rect_ply("C", 1, 800, -300, 1, 1)
    ply["outline"] = np.column_stack([300 + 300 * np.cos(t), 300 + 300 * np.sin(t)]).round(4).tolist()
    loaded = load_plybook(book(tmp_path, [ply])).ply("C")
    assert len(loaded.boundary) < 300
    assert loaded.outline.area == pytest.approx(np.pi * 300**2, rel=5e-3)


def test_enclosing_rect_of_a_dense_hull_matches_the_rotating_calipers_reference():
    """The chunked calipers equal GEOS' minimum rotated rectangle on an 8,000-point hull (area and sides)."""
    import numpy as np
    import shapely
    from plyteam.core.geometry.measures import enclosing_rect
    from shapely.geometry import Polygon

    t = np.linspace(0, 2 * np.pi, 8_000, endpoint=False)
    poly = Polygon(np.column_stack([500 * np.cos(t), 200 * np.sin(t)]))
    rect = enclosing_rect(poly)
    ref = shapely.oriented_envelope(poly)
    assert rect.length_mm * rect.width_mm == pytest.approx(ref.area, rel=1e-6)
    assert (rect.length_mm, rect.width_mm) == pytest.approx((1000.0, 400.0), rel=1e-6)


def test_tool_mesh_with_a_nan_vertex_is_refused(tmp_path, capsys):
    path = book(tmp_path)
    (path.parent / "tool.obj").write_text("v 0 0 0\nv 1000 0 0\nv nan 1000 0\nv 0 1000 0\nf 1 2 3\nf 1 3 4\n")
    edit(path, lambda d: d.update(tool={"mesh": "tool.obj"}))
    code, _o, err, out = analyze(tmp_path, path, capsys)
    assert_refused(code, err, "mesh tool.obj has vertices that are not finite numbers")
    assert not out.exists()


@pytest.mark.slow
def test_mesh_file_over_the_vertex_limit_is_refused(tmp_path, capsys):
    import numpy as np
    from plyteam.core.geometry import meshing
    from plyteam.core.inputs.plybook import MAX_MESH_VERTICES

    path = book(tmp_path)
    nx, ny = 1000, MAX_MESH_VERTICES // 1000 + 1  # a grid of triangles using every vertex
    gx, gy = np.meshgrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float))
    uv = np.column_stack([gx.ravel(), gy.ravel()])
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    meshing.write_obj(path.parent / "big.obj", np.column_stack([uv, np.zeros(len(uv))]), faces, uv)
    edit(path, lambda d: d["plies"][0].update(mesh="big.obj"))
    code, _o, err, _out = analyze(tmp_path, path, capsys)
    assert_refused(code, err, f"mesh big.obj has {nx * ny} vertices, over the limit of {MAX_MESH_VERTICES}")
