"""The gripper's bend check on every option kind, on strips whose drop curvature is known by hand.

A strip on a half cylinder of radius R bends every snake laid across it (round the arc) to R exactly:
the circle through the footprint's ends and centre is the cylinder's cross-section. The snake's minimum
is 350 mm (the default cell), so on R = 330 mm every snake option (single, pair, team) is refused with
the radius named, on R = 400 mm each is accepted. The 3000 mm course fails a robot's 1500 mm span
first (rims 2810 mm apart): the bend check must not depend on that order.
"""

from __future__ import annotations

import re

import pytest
from analysis_helpers import crown_strip, write_book
from plyteam.core.analysis.analyze import FeasibilityError, analyze
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook

CROWN_Z = 1800.0
BEND = re.compile(r"must bend to (\d+) mm < 350 mm")


def _book(tmp_path, radius: float):
    tool = {
        "shape": {
            "type": "half_cylinder",
            "radius_mm": radius,
            "length_mm": 4000.0,
            "origin_mm": [0.0, 0.0, CROWN_Z - radius],
        }
    }
    plies = [
        crown_strip("S", 1, 300, 400, 600),  # long side round the arc: one snake along it
        crown_strip("P", 2, 800, 1000, 400, offset=0.25),  # two snakes across: pair or team
        crown_strip("T", 3, 500, 3000, 400, offset=0.5),  # beyond a robot's span: team only
    ]
    path = write_book(tmp_path / f"r{radius:.0f}", plies, tool=tool)
    book = load_plybook(path)
    return book, load_cell(book.default_cell)


def test_every_snake_option_refused_below_the_minimum_bend(tmp_path):
    book, cell = _book(tmp_path, 330.0)
    with pytest.raises(FeasibilityError) as err:
        analyze(book, cell, keep_going=True)
    rep = err.value.report
    assert [p.ply_id for p in rep.plies] == ["S", "P", "T"]
    for p in rep.plies:
        snake = [r for k, r in p.reasons if k == "snake"]
        assert snake, p.ply_id
        radii = [float(m.group(1)) for r in snake if (m := BEND.match(r))]
        assert radii == [pytest.approx(330.0, abs=2.0)], (p.ply_id, snake)
    # the long course is refused by its bend, not only by the span it also fails: no team was tried
    t = [r for k, r in rep.plies[2].reasons if k == "snake"]
    assert not any("team" in r for r in t), t


def test_every_snake_option_kind_accepted_above_it(tmp_path):
    book, cell = _book(tmp_path, 400.0)
    a = analyze(book, cell)
    kinds = {p.id: {o.kind for o in p.gripper_options if o.gripper_type == "snake"} for p in a.plies}
    assert kinds == {"S": {"single"}, "P": {"pair", "team"}, "T": {"team"}}
    for p in a.plies:
        for o in p.gripper_options:
            if o.gripper_type == "snake":
                for d in o.drops:
                    assert d["bend_radius_mm"] == pytest.approx(400.0, rel=0.01)
