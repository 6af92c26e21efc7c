"""A course whose flat pattern runs against the tool's X lies on the table turned 180°, worked by hand.

Default cell: table centred at (-1700, 0), its long side along X; rails along X. Two 3000 x 400 mm
courses on the crown: N mapped as usual (u along +X from x = 400), F with the mapping's angle_deg 180
(u along -X from x = 3400, as a mirrored ``flip_uv`` export runs). Both rectangles have angle 0 in uv.

N keeps the layout: uv (u, v) lies on the table at (-3200 + u, v - 200). F turned: the table angle is
180°, offset (-1700, 0) - R(180)·(1500, 200) = (-200, 200): uv (u, v) at (-200 - u, 200 - v). Its rim
grip at u = 95 lies at table x = -295 and drops at x = 3400 - 95 = 3305; the one at u = 2905 at table
x = -3105, dropping at x = 495: each robot's grip keeps its order along the rails from pick to drop.
"""

from __future__ import annotations

import pytest
from analysis_helpers import rect_ply, write_book
from plyteam.core.analysis.analyze import analyze
from plyteam.core.base.errors import InputError
from plyteam.core.cli.main import main
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook


def _flipped(turn: float | None = None) -> dict:
    ply = rect_ply("F", 2, 3400, 200, 3000, 400, offset=0.25)
    ply["mapping"]["angle_deg"] = 180.0
    if turn is not None:
        ply["table_turn_deg"] = turn
    return ply


def _book(tmp_path, turn: float | None = None):
    return write_book(tmp_path / "b", [rect_ply("N", 1, 400, -200, 3000, 400), _flipped(turn)])


def _order_kept(option) -> bool:
    g = [p["position_mm"][0] for p in option.grips]
    d = [p["position_mm"][0] for p in option.drops]
    return (g[0] - g[1]) * (d[0] - d[1]) > 0


def test_the_analysis_turns_a_flipped_course(tmp_path):
    book = load_plybook(_book(tmp_path))
    a = analyze(book, load_cell(book.default_cell))
    n, f = a.ply("N"), a.ply("F")
    assert (n.table_turn.deg, n.table_turn.source.value) == (0.0, "layout")
    assert n.table_transform["angle_deg"] == 0.0 and n.table_transform["offset_mm"] == [-3200.0, -200.0]
    assert (f.table_turn.deg, f.table_turn.source.value) == (180.0, "drop")
    assert f.table_turn.along == pytest.approx(-1.0, abs=1e-3)
    assert f.table_transform["angle_deg"] == 180.0
    assert f.table_transform["offset_mm"] == pytest.approx([-200.0, 200.0], abs=1e-6)
    (team,) = [o for o in f.gripper_options if o.kind == "team"]
    by_u = {
        round(g["uv_mm"][0]): (g["position_mm"][0], d["position_mm"][0])
        for g, d in zip(team.grips, team.drops, strict=True)
    }
    assert by_u[95] == pytest.approx((-295.0, 3305.0), abs=0.5)
    assert by_u[2905] == pytest.approx((-3105.0, 495.0), abs=0.5)
    for p in (n, f):
        assert all(_order_kept(o) for o in p.gripper_options if len(o.grips) == 2)
    assert a.to_json()["plies"][1]["table_turn"] == {
        "deg": 180.0,
        "source": "drop",
        "along_rails_at_drop": -1.0,
    }


def test_the_plybook_may_set_the_turn(tmp_path):
    book = load_plybook(_book(tmp_path, turn=0))
    f = analyze(book, load_cell(book.default_cell)).ply("F")
    assert (f.table_turn.deg, f.table_turn.source.value) == (0.0, "plybook")
    (team,) = [o for o in f.gripper_options if o.kind == "team"]
    assert not _order_kept(team)  # as laid without the turn: the robots swap ends on the way


def test_a_turn_other_than_0_or_180_is_refused(tmp_path):
    with pytest.raises(InputError, match=r"ply F: 'table_turn_deg' must be 0 or 180, not 90$"):
        load_plybook(_book(tmp_path, turn=90))


def test_plan_and_layout_lay_the_turned_course(tmp_path):
    """The plan carries the turned grips; the simulation's layout (pure Python) lays F's flat pattern
    from them: its vertex at target x = 3400 (uv (0, 0)) at table x = -200, at x = 400 (uv (3000, 400))
    at table x = -3200."""
    from plyteam.core.motion.layout import load_layout

    path = _book(tmp_path)
    plan = tmp_path / "plan.json"
    assert (
        main(
            [
                "plan",
                "--no-verify",
                "--no-workspace-model",
                str(path),
                "--approach",
                "traditional",
                "--out",
                str(plan),
            ]
        )
        == 0
    )
    f = load_layout(plan).ply("F")
    import numpy as np

    uv_mm = f.uv * 1000.0
    for corner, table_x, target_x in (((0, 0), -200.0, 3400.0), ((3000, 400), -3200.0, 400.0)):
        k = int(np.argmin(np.linalg.norm(uv_mm - corner, axis=1)))
        assert float(np.linalg.norm(uv_mm[k] - corner)) < 1e-6
        assert f.flat[k, 0] * 1000.0 == pytest.approx(table_x, abs=0.5)
        assert f.target[k, 0] * 1000.0 == pytest.approx(target_x, abs=0.5)


def test_a_flip_uv_export_is_turned(tmp_path):
    """The issue's case: a mesh course (x 400..3400, s -200..200 on the crown) exported seen from the
    mould side, so its UVs need ``flip_uv``: loaded, u = -x runs against X. Rectangle centre (-1900, 0), angle 0; turned, the
    offset is (-1700, 0) - R(180)·(-1900, 0) = (-3600, 0): the drop at x = 3305 (u = -3305) is picked
    at table x = 3305 - 3600 = -295, the one at x = 495 at -3105, in the drops' order along the rails."""
    import numpy as np
    from analysis_helpers import cylinder_point
    from plyteam.core.geometry import meshing
    from shapely.geometry import Polygon

    folder = tmp_path / "flip"
    (folder / "meshes").mkdir(parents=True)
    xs, faces = meshing.triangulate_polygon(
        Polygon([(400, -200), (3400, -200), (3400, 200), (400, 200)]), 2000
    )
    verts = cylinder_point(xs[:, 0], xs[:, 1])
    # seen from the mould side: the export's v runs the other way round the arc; flip_uv mirrors u, so
    # the loaded pattern is (x, s) turned 180°: u = -x
    meshing.write_obj(folder / "meshes/C.obj", verts, faces, xs * np.array([1.0, -1.0]))
    ply = {"id": "C", "sequence": 1, "material": {"name": "prepreg"}, "mesh": "meshes/C.obj", "flip_uv": True}
    book = load_plybook(write_book(folder, [ply]))
    c = analyze(book, load_cell(book.default_cell)).ply("C")
    assert (c.table_turn.deg, c.table_turn.source.value) == (180.0, "drop")
    assert c.table_transform["offset_mm"] == pytest.approx([-3600.0, 0.0], abs=1e-3)
    (team,) = [o for o in c.gripper_options if o.kind == "team"]
    xs = sorted(
        (g["position_mm"][0], d["position_mm"][0]) for g, d in zip(team.grips, team.drops, strict=True)
    )
    assert xs == [pytest.approx((-3105.0, 495.0), abs=1.0), pytest.approx((-295.0, 3305.0), abs=1.0)]
