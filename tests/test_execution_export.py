"""plyteam export (issue 21): KRL handshakes, the replay from the written files, the rosbag, bad input.

The plan (tests/data/kr210_cell/table_handshake.plan.json): K1 by R1 and K4 by R2, R2's pick starting
0.5 s after R1 lifted K1 clear of the shared table. By hand: R1's points after its start are approach
(1), grip (2), vacuum (3), lift (4, the place's start at the same instant merges with it) and clear (5,
the ply 1 m towards the tool and 0.5 m up, 2.39 s into the place: the carry timed by the arm's joints,
docs/robots.md): R2 may only leave its park when R1 has published 5.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.execution import krl, parse, replay
from plyteam.core.inputs.cell import parse_cell
from plyteam.core.model.plan import read_plan

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "kr210_cell"
PLAN = DATA / "table_handshake.plan.json"


def _export(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "plyteam.core", "export", *args],
        capture_output=True,
        text=True,
        cwd=ROOT.parent,
    )


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export") / "programs"
    # the plan's motion is beyond the KR 210's limits (R2 swings A1 half a turn mid-transport, E1
    # steps its speed): the export says so and needs --force (test_joint_limits_refuse_the_export)
    r = _export(str(PLAN), "--out", str(out), "--force")
    assert r.returncode == 0, r.stderr
    return out


def _body(src: str) -> list[str]:
    return [ln.split(";")[0].strip() for ln in src.splitlines()]


@pytest.mark.slow
def test_r2_waits_for_r1_to_clear_the_table_before_its_first_motion(exported):
    lines = _body((exported / "PLY_R2.src").read_text())
    first_move = next(i for i, s in enumerate(lines) if s.startswith("SPTP XP"))
    waits = [i for i, s in enumerate(lines) if s.startswith("WAIT FOR")]
    before = [i for i in waits if i < first_move]
    assert before
    # R2's parked dwell is cut where R1 reaches a point (the PTP-timed rig keys R2 on every frame), each
    # cut a wait for R1's progress so far: the counters rise through R1's points 1..5 (approach 1.8 s,
    # grip 2.5, vacuum 4.0, lift 4.7, clear 7.1: R1 has lifted its ply clear of the table), and R2 moves
    # only after the last of them: at least point 5, R1 clear of the table
    counters = [int(lines[i].rsplit(">=", 1)[1]) for i in before]
    assert counters == sorted(counters) and counters[:5] == [1, 2, 3, 4, 5] and counters[-1] >= 5, counters
    assert lines[before[-1]] == f"WAIT FOR PEER_R1 >= {counters[-1]}"
    # no motion of R2 between its start and that wait: only its parked dwell
    assert not any(s.startswith("SPTP XP") for s in lines[: before[-1]])
    # at 100 % the wait costs R2 nothing: R1 publishes that point by the end of R2's park, its pick's start
    park_end = next(a.start_s for a in read_plan(PLAN).actions if a.robots == ("R2",) and a.kind == "pick")
    runs = replay.run(parse.read_programs(exported), {})
    first_motion = next(s.t0 for s in runs["R2"].segments if s.profile is not None or s.lin is not None)
    assert runs["R1"].published[counters[-1]] <= first_motion + 1e-6
    assert first_motion == pytest.approx(park_end, abs=0.1)


@pytest.mark.slow
def test_replay_with_r1_at_10_percent_r2_still_waits(exported):
    progs = parse.read_programs(exported)
    runs = replay.run(progs, {"R1": 0.1})
    r1, r2 = runs["R1"], runs["R2"]
    cleared = r1.published[5]
    assert cleared > 7.13 + 5.0  # R1 at 10 % clears the table long after the plan's 7.13 s
    first_motion = next(s.t0 for s in r2.segments if s.profile is not None or s.lin is not None)
    assert first_motion >= cleared - 1e-9
    # every wait of either robot ends no earlier than the peer published what it waited for
    for r, other in ((r1, r2), (r2, r1)):
        for _t0, t1, _peer, count in r.waits:
            assert t1 >= other.published[count] - 1e-9


@pytest.mark.slow
def test_every_generated_krl_file_passes_the_checker(exported):
    progs = parse.read_programs(exported)
    for rid, p in progs.items():
        mod = krl.module_name(rid)
        src, dat = (exported / f"{mod}.src").read_text(), (exported / f"{mod}.dat").read_text()
        assert krl.check(src, dat, p.model, p.track) == []
        assert src.count("\nDEF ") == 2 and src.count("\nEND\n") == 2  # the program and PLY_VEL
        # the checker finds what is broken
        assert any(
            "without END" in str(f)
            for f in krl.check(src.replace("\nEND\n", "\n", 1).rsplit("END", 1)[0], dat, p.model, p.track)
        )
        first_ptp = next(s for s in _body(src) if s.startswith("SPTP XP"))
        broken_dat = "\n".join(
            ln for ln in dat.splitlines() if not ln.startswith(f"DECL E6AXIS {first_ptp[5:]}=")
        )
        assert any("declared" in str(f) for f in krl.check(src, broken_dat, p.model, p.track))
        no_speed = "\n".join(ln for ln in src.splitlines() if not ln.startswith("PLY_VEL("))
        assert any("without a speed" in str(f) for f in krl.check(no_speed, dat, p.model, p.track))
        line = next(ln for ln in dat.splitlines() if ln.startswith(f"DECL E6AXIS {first_ptp[5:]}="))
        a2 = line.split("A2 ")[1].split(",")[0]
        out_of_range = dat.replace(line, line.replace(f"A2 {a2},", "A2 10,"))  # A2's range is -140..-5
        assert any(
            "A2 10.0 outside -140..-5" in str(f) for f in krl.check(src, out_of_range, p.model, p.track)
        )


@pytest.mark.slow
def test_the_rosbag_reads_back_with_rosbags(exported):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    trajs, grippers = {}, {}
    with Reader(exported / "rosbag") as reader:
        for conn, _t, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            if conn.msgtype == "trajectory_msgs/msg/JointTrajectory":
                trajs[conn.topic] = msg
            else:
                grippers.setdefault(conn.topic, []).append(msg.data)
    assert set(trajs) == {"/R1/joint_trajectory", "/R2/joint_trajectory"}
    for rid in ("R1", "R2"):
        msg = trajs[f"/{rid}/joint_trajectory"]
        assert msg.joint_names == [f"joint_a{k}" for k in range(1, 7)] + ["joint_e1"]
        stamps = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points])
        assert np.all(np.diff(stamps) > 0)
        assert np.allclose(np.diff(stamps), 0.012, atol=1e-6)
        text = (exported / f"PLY_{rid}.csv").read_text().splitlines()
        rows = [ln.split(",") for ln in text if not ln.startswith("# WARNING")][1:]  # --force: the warning
        assert len(rows) == len(msg.points)
        csv = np.array([[float(v) for v in r[1:8]] for r in rows])
        ros = np.array([p.positions for p in msg.points])
        assert np.allclose(np.degrees(ros[:, :6]), csv[:, :6], atol=1e-4)
        assert np.allclose(1000 * ros[:, 6], csv[:, 6], atol=1e-4)
        # one pick and one release each: vacuum on, then off, on the gripper the plan names
        g = f"/{rid}/gripper/{rid}_G1"
        assert grippers[g] == [True, False]


def _cell_doc() -> dict:
    return json.loads((DATA / "cell.json").read_text())


def test_an_output_named_twice_is_refused_in_one_line():
    doc = _cell_doc()
    doc["robots"][0]["io"]["grippers"]["R1.G2"] = 1  # R1.G1 drives $OUT[1] already
    with pytest.raises(
        InputError, match=r"robot R1: io: \$OUT\[1\] is named twice \(gripper R1.G1 and gripper R1.G2\)"
    ):
        parse_cell(doc, "cell t.json")
    doc = _cell_doc()
    doc["robots"][1]["io"]["grippers"]["R2.G3"] = 110  # inside progress_out 101..116
    with pytest.raises(
        InputError, match=r"robot R2: io: \$OUT\[110\] is named twice \(gripper R2.G3 and progress_out\)"
    ):
        parse_cell(doc, "cell t.json")
    doc = _cell_doc()
    doc["robots"][0]["io"]["peer_progress_in"]["R2"] = [101, 108]  # R2 publishes 16 signals
    with pytest.raises(InputError, match="has 8 signals but robot R2 publishes 16"):
        parse_cell(doc, "cell t.json")


def _refused(tmp_path: Path, *args: str) -> str:
    out = tmp_path / "out"
    r = _export(*args, "--out", str(out))
    assert r.returncode == 2, r.stdout + r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not out.exists()
    return r.stderr


def test_an_unknown_format_is_refused_and_nothing_written(tmp_path):
    assert "unknown format 'urscript'" in _refused(tmp_path, str(PLAN), "--format", "krl,urscript")


def test_a_plan_from_another_cell_is_refused_and_nothing_written(tmp_path):
    doc = _cell_doc()
    doc["robots"][1]["grippers"][0]["id"] = "R2.X1"
    doc["robots"][1]["io"]["grippers"] = {"R2.X1": 1, "R2.G2": 2, "R2.G3": 3}
    cell = tmp_path / "other.json"
    cell.write_text(json.dumps(doc))
    err = _refused(tmp_path, str(PLAN), "--cell", str(cell))
    assert "gripper R2.G1" in err and "another cell" in err


def test_a_plan_whose_motion_check_is_not_clean_needs_force(tmp_path):
    doc = json.loads(PLAN.read_text())
    doc["checks"]["motion"] = {"verified": False, "outcome": "not run", "collisions": None}
    for k in ("cell", "plybook"):
        doc[k] = str(DATA / doc[k])
    plan = tmp_path / "p.plan.json"
    plan.write_text(json.dumps(doc))
    assert "motion check is not clean" in _refused(tmp_path, str(plan))


@pytest.mark.slow
def test_force_writes_the_warning_in_every_file(tmp_path):
    doc = json.loads(PLAN.read_text())
    doc["checks"]["motion"] = {"verified": False, "outcome": "not run", "collisions": None}
    for k in ("cell", "plybook"):
        doc[k] = str(DATA / doc[k])
    plan = tmp_path / "p.plan.json"
    plan.write_text(json.dumps(doc))
    out = tmp_path / "out"
    r = _export(str(plan), "--out", str(out), "--force", "--format", "krl,csv")
    assert r.returncode == 0, r.stderr
    files = sorted(out.iterdir())
    assert len(files) == 6
    for f in files:
        assert "NOT FOR A REAL CELL" in "\n".join(f.read_text().splitlines()[:6]), f.name
    shutil.rmtree(out)


@pytest.mark.slow
def test_the_plans_recorded_motion_check_is_the_continuous_checks():
    """The plan file's checks.motion says what the continuous check finds on the plan's own motion: clean
    only with no collision and no self contact (the file once said clean by hand while R2's bar met its
    A1 turret, scripts/table_handshake_plan.py re-makes it)."""
    from plyteam.core.checks.clearance.check import check_plan

    doc = json.loads(PLAN.read_text())
    report = check_plan(PLAN)
    motion = doc["checks"]["motion"]
    found = report["collisions"] + report["self_contacts"]
    assert motion["verified"] is (not found)
    assert motion["outcome"] == ("unresolved" if found else "clean")
    assert motion["collisions"] == len(report["collisions"])
    for c in report["self_contacts"]:
        assert f"{c['robot']} " in motion["reason"] and "self contact" in motion["reason"]
        assert f"{c['time_s'][0]:.2f}-{c['time_s'][1]:.2f} s" in motion["reason"]


def test_a_robot_without_a_model_is_refused_before_any_motion_is_computed(tmp_path):
    doc = _cell_doc()
    del doc["robots"][0]["model"]  # R1 is then the arm sized from its reach: no real arm to program
    doc["robots"][0]["reach_mm"] = 2700.0
    cell = tmp_path / "nomodel.json"
    cell.write_text(json.dumps(doc))
    err = _refused(tmp_path, str(PLAN), "--cell", str(cell))
    assert "robot R1 names no model in the cell" in err and '"model": "KR 210 R2700-2"' in err, err
    assert "re-plan" in err, err


def test_the_export_trusts_only_a_clean_record_of_the_same_continuous_check():
    """A plan its own verify loop checked clean with the continuous check, counting joint-limit
    findings, is not checked again (minutes and gigabytes at 120 plies); any other record is."""
    from plyteam.core.checks.clearance.check import METHOD
    from plyteam.core.execution.export import checked_by_its_loop
    from plyteam.core.model.plan import Plan

    doc = json.loads(PLAN.read_text())
    doc["checks"]["motion"] = {"verified": True, "outcome": "clean", "collisions": 0}
    doc["planner"]["verify"] = {**doc["planner"].get("verify", {}), "check": METHOD, "limits": 0}
    assert checked_by_its_loop(Plan.from_json(doc))
    older = {**doc, "planner": {**doc["planner"], "verify": {"check": METHOD}}}  # before the loop saw limits
    assert not checked_by_its_loop(Plan.from_json(older))
    sampled = {
        **doc,
        "planner": {**doc["planner"], "verify": {"check": "motion check (robots only)", "limits": 0}},
    }
    assert not checked_by_its_loop(Plan.from_json(sampled))
    unclean = {
        **doc,
        "checks": {**doc["checks"], "motion": {"verified": False, "outcome": "unresolved", "collisions": 0}},
    }
    assert not checked_by_its_loop(Plan.from_json(unclean))
