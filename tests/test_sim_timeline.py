"""The simulated motion is split by the cell's timing, the numbers the planner timed the actions with."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from plyteam.core.inputs.cell import load_cell
from plyteam.core.motion.timeline import phases, ply_events
from sim_plans import make_plan


def test_pick_phases_follow_approach_vacuum_and_lift_times():
    t = load_cell(__import__("sim_plans").SAMPLE.parent / "cell.json").timing
    slow_vacuum = replace(t, approach_s=2.0, vacuum_s=4.0, lift_s=2.0)
    p = phases(slow_vacuum, 8.0, 14.0, 8.0, 0.5, False)
    assert (p.pick_contact, p.pick_dwell) == pytest.approx((0.25, 0.75))
    q = phases(replace(t, approach_s=6.0, vacuum_s=1.0, lift_s=1.0), 8.0, 14.0, 8.0, 0.5, False)
    assert q.pick_contact == pytest.approx(0.75) and q.pick_hover < q.pick_contact < q.pick_dwell < 1
    # a bigger ply takes longer to drape: its transport ends earlier in the same place action
    assert phases(t, 8.0, 14.0, 8.0, 1.0, False).place_over < phases(t, 8.0, 14.0, 8.0, 0.1, False).place_over


@pytest.mark.slow
def test_ply_events_use_the_cells_timing(tmp_path):
    from plyteam.core.motion.layout import load_layout

    make_plan(tmp_path / "plan.json", ["P08"], ["R1"])
    cell = json.loads((__import__("sim_plans").SAMPLE.parent / "cell.json").read_text())
    t = cell["timing"]
    layout = load_layout(tmp_path / "plan.json", None, 40.0)
    ev = ply_events(layout)["P08"]
    share = t["approach_s"] / (t["approach_s"] + t["vacuum_s"] + t["lift_s"])
    assert (ev.grip - ev.pick_start) / (ev.lift - ev.pick_start) == pytest.approx(share)
