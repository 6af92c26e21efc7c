"""The continuous check as the simulation's verdict (issue 20 item 5): a joint turned faster than the
arm model allows, a self contact or a clearance below the cell's safety distance fail the report, named;
a clean plan stays ok. Core only: hand-made motions and hand-made report blocks, no Blender."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.checks.clearance import verdicts
from plyteam.core.checks.clearance.bodies import RobotBodies
from plyteam.core.checks.clearance.check import limits
from plyteam.core.inputs.cell import Acceptance
from plyteam.core.model import report as rep
from plyteam.core.model.kinds import LimitKind
from plyteam.core.motion.layout import load_layout
from plyteam.core.motion.trajectory import trajectories

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "kr210_cell"
PLAN = DATA / "table_handshake.plan.json"
#: KR 210 R2700-2, A1's top speed in the catalogue (the manufacturer's URDF, 2.0384 rad/s), deg/s
A1_TOP_DEG_S = math.degrees(2.0384)


def _spun(step_deg_over_top: float):
    """R1 of the table-handshake plan (KR 210 R2700-2) held still in its first key's joints, except A1,
    which turns in one segment (keys k..k+1) by ``step_deg_over_top`` × its top speed × the segment's
    duration, toward A1 = 0 (its range is ±185°). Returns the layout, the trajectory, t_k and the
    rate (deg/s) worked out by hand: the turn over the segment's duration."""
    layout = load_layout(PLAN, cloth=False)
    tr = trajectories(layout, 24, 20)["R1"]
    k = len(tr.times) // 2
    dt = float(tr.times[k + 1] - tr.times[k])
    turn_deg = step_deg_over_top * A1_TOP_DEG_S * dt
    q = np.repeat(tr.q[:1], len(tr.times), axis=0)
    a1_deg = -math.degrees(q[0, 0])  # rig A1 = -KUKA A1 (core.motion.kinematics.SIGN)
    sign = -1.0 if a1_deg > 0 else 1.0  # toward 0: stays within ±185°
    q[k + 1 :, 0] -= sign * math.radians(turn_deg)  # KUKA A1 moves by sign · turn_deg
    return layout, dataclasses.replace(tr, q=q), float(tr.times[k]), turn_deg / dt


@pytest.mark.slow
def test_a_joint_turned_faster_than_the_model_allows_is_flagged_with_robot_joint_and_time():
    layout, tr, t_k, rate = _spun(1.5)  # 1.5 × 116.79 = 175.19 deg/s, by hand
    assert rate == pytest.approx(1.5 * A1_TOP_DEG_S)
    found = verdicts.replayed_motion(layout, {"R1": tr}, float(tr.times[-1]))
    assert found.limits == (
        rep.LimitViolation(
            "R1", "A1", LimitKind.SPEED, round(t_k, 3), round(rate, 3), round(A1_TOP_DEG_S, 3), "deg/s"
        ),
    )
    assert found.models == {"R1": "KR 210 R2700-2", "R2": "KR 210 R2700-2"} and not found.unchecked
    assert not found.ok
    line = f"joint speed R1 A1 at {round(t_k, 3)} s: {round(rate, 3):g} deg/s, faster than its top speed 116.792 deg/s"
    assert line in found.flags
    # in the simulation's report it is flagged, the verdict fails, and the document is schema-valid
    sim = rep.with_continuous(_bare_report(), found)
    assert line in sim.flagged and sim.ok is False
    assert rep.from_json(sim.to_json()) == sim


def test_a_joint_just_under_its_top_speed_is_not_flagged():
    layout, tr, _, rate = _spun(0.99)
    assert rate < A1_TOP_DEG_S
    assert limits(layout, {"R1": RobotBodies.of(tr)}) == []
    _, tr, t_k, _ = _spun(1.01)
    found = limits(layout, {"R1": RobotBodies.of(tr)})
    assert [(v["robot"], v["joint"], v["kind"], v["time_s"]) for v in found] == [
        ("R1", "A1", "speed", round(t_k, 3))
    ]


def _bare_report() -> rep.SimulationReport:
    """A simulation report of nothing failing: no plies, no sampled collision."""
    return rep.SimulationReport(
        plan="/x/plan.json",
        frames=(1, 10),
        fps=24,
        time_scale=20.0,
        frames_checked_for_collisions=5,
        max_ik_error_mm={"R1": 0.0, "R2": 0.0},
        acceptance=Acceptance(),
        plies=(),
        collisions=(),
        self_contacts=(),
        trips=(),
        flagged=(),
    )


def _check(**found) -> rep.ContinuousCheck:
    base = dict(
        method="conservative advancement",
        safety_distance_mm=500.0,
        models={"R1": "KR 210 R2700-2", "R2": None},
        clearance=(rep.PairClearance(("R1", "R2"), 320.0, 319.5, 52.5, ("R1_A5", "R2_beam")),),
        collisions=(),
        self_contacts=(),
        limits=(),
        safety=(),
        evaluations=100,
    )
    return rep.ContinuousCheck(**(base | found))


def test_a_self_contact_or_a_clearance_below_the_safety_distance_fails_the_verdict(tmp_path):
    touch = rep.SelfContact("R2", (24.933, 25.365), ("R2_beam/R2_A1",))
    close = rep.SafetyRange(("R1", "R2"), (50.1, 52.0), ("R1_A5/R2_beam",), 320.0, 500.0)
    cases = {
        "self contact R2 at 24.933-25.365 s (continuous check: R2_beam/R2_A1)": _check(
            self_contacts=(touch,)
        ),
        "clearance R1 / R2 320 mm below the safety distance 500 mm at 50.1-52.0 s (R1_A5/R2_beam)": _check(
            safety=(close,)
        ),
    }
    for line, check in cases.items():
        sim = rep.with_continuous(_bare_report(), check)
        assert sim.flagged == (line,) and sim.ok is False
        path = tmp_path / "simulation.json"
        rep.write_report(path, sim)  # validated against the schema first
        doc = json.loads(path.read_text())
        assert doc["ok"] is False and doc["flagged"] == [line] and doc["continuous"]["ok"] is False
        assert doc["continuous"]["unchecked"] == [
            "R2: no arm model in the cell, joints A1..A6 not checked for range or speed (E1's range is)"
        ]
        assert rep.load_report(path) == sim
        # the motion check's report fails on it too
        motion = rep.MotionReport("/x/plan.json", 24, 20.0, 4, 0.2, 100, (), (), {}, check)
        assert motion.flagged == (line,) and not motion.ok
        assert rep.from_json(motion.to_json()) == motion


def test_a_report_that_hides_a_finding_is_refused():
    doc = rep.with_continuous(
        _bare_report(), _check(self_contacts=(rep.SelfContact("R2", (1.0, 2.0), ("a/b",)),))
    )
    doc = doc.to_json()
    doc["continuous"]["ok"] = True
    with pytest.raises(InputError, match="invalid report"):
        rep.from_json(doc)
    doc["continuous"]["ok"], doc["flagged"], doc["ok"] = False, [], True
    with pytest.raises(InputError, match="invalid report"):
        rep.from_json(doc)  # ok with nothing flagged: the schema holds ok to flagged


@pytest.mark.slow
def test_a_clean_plan_stays_ok_and_says_what_it_did_not_check(tmp_path):
    sys.path.insert(0, str(ROOT / "tests"))
    from sim_plans import make_plan

    plan = tmp_path / "plan.json"
    make_plan(plan, ["P08"], ["R1"])  # P08 by R1 alone: nothing to meet but the table and the tool
    found = verdicts.plan_motion(load_layout(plan, cloth=False))
    assert found.ok and found.flags == ()
    assert not found.collisions and not found.self_contacts and not found.limits and not found.safety
    assert {c.between for c in found.clearance} == {("R1", "table"), ("R1", "tool"), ("R1", "self")}
    assert all(c.min_mm > 0 for c in found.clearance)
    # the sample's cell names no arm model: A1..A6 are not checked, and the report says so
    assert found.models == {"R1": None} and found.unchecked == (
        "R1: no arm model in the cell, joints A1..A6 not checked for range or speed (E1's range is)",
    )
    sim = rep.with_continuous(_bare_report(), found)
    assert sim.ok and sim.flagged == ()


@pytest.mark.slow
def test_the_export_refuses_a_plan_recorded_clean_whose_motion_has_a_self_contact(tmp_path):
    """The table-handshake plan's R2 bar meets its own A1 turret (docs/execution.md); a copy whose
    checks.motion claims clean is still refused, in one line naming it; --force writes the warning."""
    doc = json.loads(PLAN.read_text())
    doc["checks"]["motion"] = {"verified": True, "outcome": "clean", "collisions": 0}
    for k in ("cell", "plybook"):
        doc[k] = str(DATA / doc[k])
    plan = tmp_path / "p.plan.json"
    plan.write_text(json.dumps(doc))
    out = tmp_path / "out"

    def export(*args):
        return subprocess.run(
            [
                sys.executable,
                "-m",
                "plyteam.core",
                "export",
                str(plan),
                "--out",
                str(out),
                "--format",
                "krl",
                *args,
            ],
            capture_output=True,
            text=True,
            cwd=ROOT.parent,
        )

    r = export()
    assert r.returncode == 2 and not out.exists()
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in r.stderr
    assert "fails the continuous check" in err[0] and "self contact R2 at" in err[0] and "R2_A1" in err[0]
    r = export("--force")
    assert r.returncode == 0, r.stderr
    head = (out / "PLY_R2.src").read_text().splitlines()[:6]
    assert any("NOT FOR A REAL CELL" in ln and "self contact R2" in ln for ln in head)
