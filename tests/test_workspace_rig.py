"""The workspace model's envelopes from the rig's bodies (core.checks.rig_envelopes, issue 20 items 1, 4).

Hand-made case on the generated plate cell (R1's rail at y = -2200, R2's at y = +2200, snake pads 600 mm
long, safety distance 500 mm): R1 drapes ply S001 with one pad laid flat at (1500, 0, 900) along X, R2
drapes S002 with one pad at (2500, 0, 900) along X, each carriage abreast of its drop (shoulder at the
drop's x), no payload. By hand:

* straight links (shoulder -> gripper point, thickened by 150 mm + 25 mm): R1's drape box spans
  x 1325..1675, R2's 2325..2675, and they overlap in y and z: 650 mm apart >= 500, no conflict;
* the rig: each pad runs 300 mm either side of its contact point along X, so R1's pad reaches x = 1800
  and R2's x = 2200 at the same y and z: at most 400 mm apart < 500, a conflict the straight links miss.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from plyteam.core.checks import rig_envelopes
from plyteam.core.checks.phases import Phase
from plyteam.core.checks.rig_envelopes import ENVELOPES_KEY, RIG
from plyteam.core.checks.workspace import phase_conflicts, straight_envelopes, workspace_violations
from plyteam.core.model.instance import Instance, Option, Rail
from plyteam.core.model.schedule import Schedule, cycle_actions
from plyteam.core.synthetic.books import write_synthetic_plybook

RAILS = (
    Rail((-2000.0, -2200.0, 0.0), (1.0, 0.0, 0.0), 1000.0, 500.0, 800.0, 2.5, 1500.0),
    Rail((-2000.0, 2200.0, 0.0), (1.0, 0.0, 0.0), 1000.0, 500.0, 800.0, 2.5, 1500.0),
)
PAD_HALF_MM = 300.0  # the cell's snake: 600 mm long


def _pose(g: str, xyz) -> dict:
    return {
        "gripper": g,
        "uv_mm": [95.0, 150.0],
        "position_mm": list(xyz),
        "normal": [0.0, 0.0, 1.0],
        "direction": [1.0, 0.0, 0.0],
    }


def _option(robot: str, grip, drop, axis: float) -> Option:
    g = f"{robot}.G1"
    drop_pose = _pose(g, drop) | {"bend_radius_mm": None}
    grip_pose = _pose(g, grip) | {"angle_deg": 0.0}
    return Option(
        0,
        (robot,),
        (g,),
        "single",
        5.5,
        18.0,
        (11.0,),
        axis_mm=(axis,),
        grips=(grip_pose,),
        drops=(drop_pose,),
        transport_s=8.0,
        payload_mm=0.0,
    )


@pytest.fixture(scope="module")
def book(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plate2")
    write_synthetic_plybook(2, out, 1)
    return out


def _instance(book: Path, rig: bool) -> Instance:
    a = _option("R1", (-1700.0, -400.0, 900.0), (1500.0, 0.0, 900.0), 3500.0)  # shoulder x = -2000 + 3500
    b = _option("R2", (-1700.0, 400.0, 900.0), (2500.0, 0.0, 900.0), 4500.0)
    meta = {"plybook": str(book / "plybook.json"), "cell": str(book / "cell.json"), ENVELOPES_KEY: RIG}
    if not rig:
        meta.pop(ENVELOPES_KEY)  # names its sources but keeps the default straight links
    return Instance(
        "pads",
        ("R1", "R2"),
        ("S001", "S002"),
        ((a,), (b,)),
        (),
        table_axis_mm=(500.0, 500.0),
        safety_distance_mm=500.0,
        rails=RAILS,
        workspace_model=True,
        meta=meta,
    )


DRAPES = (("S001", 0, "R1", Phase.DRAPE, 0), ("S002", 0, "R2", Phase.DRAPE, 0))


def test_straight_links_miss_the_pads_the_rig_shows(book):
    straight = _instance(book, rig=False)
    env = straight_envelopes(straight)
    assert env[DRAPES[0]].lo[0] == pytest.approx(1325.0) and env[DRAPES[1]].hi[0] == pytest.approx(2675.0)
    assert env[DRAPES[0]].distance(env[DRAPES[1]]) == pytest.approx(650.0)
    assert DRAPES not in phase_conflicts(straight)

    inst = _instance(book, rig=True)
    rig = rig_envelopes.rig_envelopes(inst)
    r1, r2 = rig[DRAPES[0]], rig[DRAPES[1]]
    # the pad tips, by hand: R1's +X end at x = 1800, R2's -X end at x = 2200, both at y = 0, z = 900
    (lo1, hi1), (lo2, hi2) = r1.bodies, r2.bodies  # each rig box's hull over the drape
    tip1 = r1.names.index("R1.G1_s+3")
    tip2 = r2.names.index("R2.G1_s-3")
    assert hi1[tip1][0] >= 1500.0 + PAD_HALF_MM - 1.0
    assert lo2[tip2][0] <= 2500.0 - PAD_HALF_MM + 1.0
    for lo, hi, i in ((lo1, hi1, tip1), (lo2, hi2, tip2)):
        assert lo[i][1] <= 0.0 <= hi[i][1] and lo[i][2] <= 905.0 and hi[i][2] >= 900.0
    d, _a, _b = r1.distance(r2)
    assert d <= 2500.0 - 1500.0 - 2 * PAD_HALF_MM + 1.0  # <= 400 mm < 500
    assert DRAPES in phase_conflicts(inst)


def test_the_independent_check_reads_the_same_bodies(book):
    inst = _instance(book, rig=True)
    # both drape at once: R2 starts 2 s after R1, so both sit at their drops over 15.5..23.5 s
    acts = []
    for ply, start in (("S001", 0.0), ("S002", 2.0)):
        pick, place, rets = cycle_actions(inst, ply, 0, start)
        acts += [pick, place, *rets]
    together = Schedule("hand", tuple(acts))
    lines = workspace_violations(inst, together)
    assert any("R1 drape S001 while R2 drape S002" in line for line in lines)
    # the straight links at the drops: 1000 mm apart in x everywhere, less 2 x 150 mm: 700 mm >= 500
    straight = workspace_violations(replace(inst, meta={}), together)
    assert not any("R1 drapes S001 while R2 drapes S002" in line for line in straight)
