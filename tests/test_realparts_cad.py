"""CAD inputs checked against geometry worked out by hand, and bad CAD files: one line, exit 2, no output.

STEP: one bicubic Bezier face with a control net at x 0, 400, 800, 1200 and y 0, 300, 600, 900, z = 0
except the inner control points at z = 90: the surface point at (s, t) = (1/2, 1/2) is
z = 90 * (2 * 3/8)^2 = 50.625 mm (Bernstein weights 1/8, 3/8, 3/8, 1/8), corners at z = 0.
DXF: a 2000 x 1000 rectangle rounded with R 50 has 2e6 - (4 - pi) 50^2 = 1 997 854.1 mm2; an obround
of two 700 mm lines and two R 250 arcs 350 000 + pi 250^2 = 546 349.5 mm2; a 10 x 5 in rectangle in a
drawing with $INSUNITS = 1 (inches) is 254 x 127 mm. The plybook tests drape on TROUGH, the same net
with z = 90 on both inner rows in y for every x: z = 270 t (1 - t), a developable (single-curved) face.
"""

from __future__ import annotations

import json

import ezdxf
import numpy as np
import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.cli.main import main
from plyteam.core.inputs.cad import read_brep, read_dxf_outline
from plyteam.core.synthetic.books import cell_document
from plyteam.core.synthetic.stepwrite import write_step

NET = np.array(
    [
        [[x, y, 90.0 if (0 < i < 3 and 0 < j < 3) else 0.0] for j, y in enumerate((0, 300, 600, 900))]
        for i, x in enumerate((0, 400, 800, 1200))
    ]
)

TROUGH = np.array(
    [
        [[x, y, 90.0 if 0 < j < 3 else 0.0] for j, y in enumerate((0, 300, 600, 900))]
        for x in (0, 400, 800, 1200)
    ]
)


def test_step_tool_is_the_bezier_surface(tmp_path):
    write_step(tmp_path / "t.step", NET)
    v, f = read_brep(tmp_path / "t.step", "tool")
    assert len(f) > 100
    assert v.min(axis=0) == pytest.approx([0, 0, 0], abs=1e-3)
    assert v.max(axis=0) == pytest.approx([1200, 900, 50.625], abs=0.06)  # chord tolerance 0.05 mm
    top = v[np.argmax(v[:, 2])]  # the crown is the centre (s, t) = (1/2, 1/2)
    assert top[:2] == pytest.approx([600, 450], abs=60.0)


def _dxf(path, draw, units=4):
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = units
    draw(doc.modelspace())
    doc.saveas(path)
    return path


def test_rounded_rectangle_from_bulges(tmp_path):
    b = np.tan(np.radians(90) / 4)
    pts = [
        (-950, -500, 0, 0, 0),
        (950, -500, 0, 0, b),
        (1000, -450, 0, 0, 0),
        (1000, 450, 0, 0, b),
        (950, 500, 0, 0, 0),
        (-950, 500, 0, 0, b),
        (-1000, 450, 0, 0, 0),
        (-1000, -450, 0, 0, b),
    ]
    p = read_dxf_outline(
        _dxf(tmp_path / "r.dxf", lambda m: m.add_lwpolyline(pts, format="xyseb", close=True)), "x"
    )
    assert p.area == pytest.approx(2e6 - (4 - np.pi) * 2500, rel=1e-4)


def test_obround_from_a_chain_of_lines_and_arcs(tmp_path):
    def draw(m):
        m.add_line((-350, -250), (350, -250))
        m.add_arc((350, 0), 250, -90, 90)
        m.add_line((350, 250), (-350, 250))
        m.add_arc((-350, 0), 250, 90, 270)

    p = read_dxf_outline(_dxf(tmp_path / "o.dxf", draw), "x")
    assert p.area == pytest.approx(350000 + np.pi * 250**2, rel=1e-4)


def test_inches_and_a_circular_hole(tmp_path):
    def draw(m):
        m.add_lwpolyline([(0, 0), (10, 0), (10, 5), (0, 5)], close=True)
        m.add_circle((5, 2.5), 1.0)

    p = read_dxf_outline(_dxf(tmp_path / "i.dxf", draw, units=1), "x")
    assert p.bounds == pytest.approx((0, 0, 254, 127), abs=1e-6)
    assert len(p.interiors) == 1
    assert p.area == pytest.approx(254 * 127 - np.pi * 25.4**2, rel=1e-4)


def test_closed_spline_outline(tmp_path):
    t = np.linspace(0, 2 * np.pi, 33)
    p = read_dxf_outline(
        _dxf(tmp_path / "s.dxf", lambda m: m.add_spline([(200 * np.cos(u), 100 * np.sin(u), 0) for u in t])),
        "x",
    )
    assert p.area == pytest.approx(np.pi * 200 * 100, rel=0.01)


@pytest.mark.parametrize(
    ("draw", "message"),
    [
        (lambda m: m.add_line((0, 0), (100, 0)), "has no closed outline"),
        (lambda m: (m.add_circle((0, 0), 50), m.add_circle((500, 0), 50)), "holds 2 separate outlines"),
    ],
)
def test_bad_dxf(tmp_path, draw, message):
    with pytest.raises(InputError, match=message):
        read_dxf_outline(_dxf(tmp_path / "b.dxf", draw), "ply A")


def _book(folder, tool="tool.step", dxf_draw=None, seed=(600.0, 450.0, 67.5), outline=None):
    folder.mkdir(parents=True)
    write_step(folder / "tool.step", TROUGH + [100, -450, 800])  # x 100..1300, y -450..450, on a 800 mm stand
    drape = {"seed_mm": [seed[0] + 100, seed[1] - 450, seed[2] + 800], "direction": [1, 0, 0], "step_mm": 10}
    if dxf_draw is not None:
        _dxf(folder / "p.dxf", dxf_draw)
        drape["dxf"] = "p.dxf"
    else:
        drape["outline"] = outline or [[0, 0], [400, 0], [400, 300], [0, 300]]
    doc = {
        "units": "mm",
        "tool": {"mesh": tool},
        "plies": [{"id": "A", "material": {"name": "fabric", "areal_weight_gsm": 300}, "drape": drape}],
    }
    (folder / "plybook.json").write_text(json.dumps(doc))
    (folder / "cell.json").write_text(json.dumps(cell_document(1300.0)))
    return folder / "plybook.json"


@pytest.mark.slow
def test_draped_ply_from_step_and_dxf_analyses(tmp_path, capsys):
    path = _book(
        tmp_path / "b",
        dxf_draw=lambda m: m.add_lwpolyline([(0, 0), (400, 0), (400, 300), (0, 300)], close=True),
    )
    out = tmp_path / "a.json"
    assert main(["analyze", str(path), "--out", str(out)]) == 0
    ply = json.loads(out.read_text())["plies"][0]
    assert ply["area_mm2"] == pytest.approx(120000, rel=1e-6)
    assert ply["draped_area_mm2"] == pytest.approx(120000, rel=0.005)
    assert ply["curvature"] == "single"
    assert ply["max_shear_deg"] < 0.5  # developable: the net does not shear
    assert ply["gripper_options"]


def _noface(folder):
    folder.mkdir(parents=True, exist_ok=True)
    write_step(folder / "x.step", NET)
    text = (folder / "x.step").read_text()
    import re

    text = re.sub(
        r"MANIFOLD_SURFACE_SHAPE_REPRESENTATION\('tool',\(#(\d+),#\d+\)",
        r"SHAPE_REPRESENTATION('tool',(#\1)",
        text,
    )
    (folder / "tool.step").write_text(text)


BAD = {
    "STEP without faces": (lambda f: _book(f), _noface, "tool.step has no faces"),
    "not a STEP file": (
        lambda f: _book(f),
        lambda f: (f / "tool.step").write_text("hello"),
        "tool.step is not a readable STEP file",
    ),
    "DXF without a closed outline": (
        lambda f: _book(f, dxf_draw=lambda m: m.add_line((0, 0), (10, 0))),
        None,
        "p.dxf has no closed outline",
    ),
    "seed off the tool": (lambda f: _book(f, seed=(600.0, 450.0, 80.0)), None, "mm off the tool surface"),
    "boundary larger than the tool": (
        lambda f: _book(f, outline=[[0, 0], [1500, 0], [1500, 300], [0, 300]]),
        None,
        "the ply does not fit on the tool",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_cad_one_line_exit_2_no_output(tmp_path, capsys, case):
    make, spoil, message = BAD[case]
    path = make(tmp_path / "b")
    if spoil is not None:
        spoil(tmp_path / "b")
    out = tmp_path / "out"
    out.mkdir()
    assert main(["analyze", str(path), "--out", str(out / "a.json")]) == 2
    cap = capsys.readouterr()
    assert (
        cap.err.count("\n") == 1 and cap.err.startswith("plyteam analyze: error: ") and message in cap.err
    ), cap.err
    assert "Traceback" not in cap.err and "ERR" not in cap.out + cap.err
    assert list(out.iterdir()) == []


def test_drape_command_writes_a_plybook_mesh(tmp_path, capsys):
    """``plyteam drape`` on the developable TROUGH: the OBJ is a mesh ply (UV = flat pattern, mm) whose
    draped area equals the flat one and whose vertices lie on z = 270 t (1 - t) (t = (y + 450) / 900)."""
    write_step(tmp_path / "t.step", TROUGH + [100, -450, 800])
    _dxf(tmp_path / "p.dxf", lambda m: m.add_lwpolyline([(0, 0), (400, 0), (400, 300), (0, 300)], close=True))
    out = tmp_path / "p.obj"
    assert (
        main(
            [
                "drape",
                str(tmp_path / "t.step"),
                str(tmp_path / "p.dxf"),
                "--seed",
                "700",
                "0",
                "867.5",
                "--direction",
                "1",
                "0",
                "0",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert "max shear 0.0" in capsys.readouterr().out
    from plyteam.core.inputs.plybook import _read_mesh

    v, f, uv = _read_mesh(out, "x", need_uv=True)
    t = (v[:, 1] + 450) / 900
    assert np.abs(v[:, 2] - 800 - 270 * t * (1 - t)).max() < 0.1
    tri = v[f]
    draped = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    assert draped == pytest.approx(120000, rel=0.005)
    assert np.ptp(uv, axis=0) == pytest.approx([400, 300], abs=1e-3)


@pytest.mark.slow
def test_ply_given_by_its_boundary_curve_on_the_tool(tmp_path):
    """Corners x 600..1000, y -150..150 on TROUGH (z = 800 + 270 t (1 - t), t = (y + 450) / 900, so
    z = 860 there): the flat pattern is 400 long and as wide as the arc across,
    450 * integral_{-1/3}^{1/3} sqrt(1 + 0.09 s^2) ds = 300.5 mm: 120 200 mm2."""
    path = _book(tmp_path / "b")
    doc = json.loads(path.read_text())
    corners = [[600, -150, 860], [1000, -150, 860], [1000, 150, 860], [600, 150, 860]]
    doc["plies"][0]["drape"] = {"seed_mm": [800, 0, 867.5], "direction": [1, 0, 0], "boundary_mm": corners}
    path.write_text(json.dumps(doc))
    from plyteam.core.inputs.plybook import load_plybook

    ply = load_plybook(path).plies[0]
    assert ply.outline.area == pytest.approx(400 * 300.5, rel=0.005)
    assert np.ptp(ply.uv[:, 0]) == pytest.approx(400, abs=1.0)
