"""The typed simulation and motion-check reports (core/model/report.py) and their JSON Schema.

A hand-made report checks the dump (summary, verdicts, ``ok`` worked out by hand) and the round trip;
the real reports of a small simulation (P08, ``p08_simulated``) and of the motion check (the batch
child, ``--robots-only``) must validate against ``schemas/report.schema.json`` as written.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.inputs.cell import Acceptance
from plyteam.core.model import report as rp
from plyteam.core.model.kinds import Verdict


def _ply(
    ply: str, rms: float | None, mx: float | None, sag: float, reasons: tuple[str, ...] = ()
) -> rp.PlyResult:
    return rp.PlyResult(
        ply=ply,
        deviation_rms_mm=rms,
        deviation_max_mm=mx,
        deviation_normal_rms_mm=None,
        deviation_in_plane_rms_mm=None,
        settled_frame=40 if rms is not None else None,
        sag_mm=sag,
        sag_peak_mm=sag + 5.0,
        gripper_stretch=0.001,
        max_edge_strain=0.002,
        breakaway=False,
        inside_tool_mm=0.5,
        inside_tool_vertices=0,
        frames=rp.PlyFrames(grip=2, release=30, frozen=40),
        pressed=False,
        drape=rp.PlyMaterial("UD-T700", "prepreg_ud", 300.0, 60.0, None, True, ("shear",)),
        reasons=reasons,
    )


def _hand_made() -> rp.SimulationReport:
    return rp.SimulationReport(
        plan="/x/plan.json",
        frames=(1, 90),
        fps=6,
        time_scale=10.0,
        frames_checked_for_collisions=45,
        max_ik_error_mm={"R1": 0.01, "R-2": 0.02},
        acceptance=Acceptance(),
        plies=(
            _ply("P1", 3.0, 9.0, 20.0),
            _ply("P2", 5.0, 12.5, 160.0, ("sags 160 mm while carried > limit 150 mm (grippers too close?)",)),
            _ply("P3", None, None, 0.0, ("never settled on the tool (no deviation measured)",)),
        ),
        collisions=(rp.Collision(("R1", "R-2"), (1.5, 3.0), ("A6/A6",), (10, 19)),),
        self_contacts=(rp.SelfContact("R1", (2.0, 2.5), ("A4/base",)),),
        trips=(),
        flagged=("ply P2: sags", "ply P3: never settled", "collision R1 / R-2 frames 10-19 (1.5-3.0 s)"),
        timings_s={"bake_s": 12.5, "engine": "BLENDER_WORKBENCH", "render_workers": 1},
    )


def test_a_hand_made_report_dumps_its_summary_and_verdicts_and_reads_back_equal():
    rep = _hand_made()
    doc = rep.to_json()
    rp.validate(doc)
    # by hand: RMS of the settled plies 3.0 and 5.0 -> mean 4.0; max of the maxima 12.5; P2 and P3 fail
    assert doc["summary"] == {
        "plies": 3,
        "deviation_rms_mm_mean": 4.0,
        "deviation_max_mm": 12.5,
        "max_sag_mm": 160.0,
        "breakaways": 0,
        "collisions": 1,
        "plies_failed": 2,
    }
    assert [doc["plies"][p]["verdict"] for p in ("P1", "P2", "P3")] == ["ok", "FAIL", "FAIL"]
    assert doc["ok"] is False and doc["collisions"][0]["between"] == ["R1", "R-2"]
    assert doc["plies"]["P1"]["material"] == "UD-T700" and doc["plies"]["P1"]["class_defaults_used"] == [
        "shear"
    ]
    assert list(doc["plies"]["P1"])[-2:] == ["verdict", "reasons"]  # the key order of simulation.json
    back = rp.from_json(json.loads(json.dumps(doc)))
    assert back == rep
    assert back.ply("P2").verdict is Verdict.FAIL and back.ply("P1").verdict is Verdict.OK


def test_non_finite_numbers_are_written_as_null():
    rep = _hand_made()
    doc = rp.SimulationReport(**{**rep.__dict__, "max_ik_error_mm": {"R1": float("nan")}}).to_json()
    assert doc["max_ik_error_mm"] == {"R1": None}
    rp.validate(doc)


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (lambda d: d["plies"]["P1"].update(verdict="FAIL"), "plies/P1/reasons"),  # FAIL without a reason
        (lambda d: d["plies"]["P2"].update(verdict="fail"), "plies/P2/verdict"),
        (lambda d: d.update(ok=True), "flagged"),  # ok with flags
        (lambda d: d["plies"]["P1"].pop("sag_mm"), "plies/P1"),
        (lambda d: d["plies"]["P1"].update(sag_mn=1.0), "plies/P1"),  # misspelt key
        (lambda d: d["collisions"][0].pop("frames"), "collisions/0"),
        (lambda d: d["summary"].update(plies=-1), "summary/plies"),
    ],
)
def test_the_schema_refuses_a_broken_report_naming_where(change, where, tmp_path):
    doc = copy.deepcopy(_hand_made().to_json())
    change(doc)
    with pytest.raises(InputError) as err:
        rp.validate(doc, "sim.json")
    assert str(err.value).startswith(f"sim.json: invalid report at {where}"), str(err.value)


def test_a_report_of_another_version_is_refused_by_name():
    doc = _hand_made().to_json()
    doc["schema"] = "plyteam.simulation/9"
    with pytest.raises(InputError, match="sim.json: schema is 'plyteam.simulation/9'"):
        rp.from_json(doc, "sim.json")


def test_write_report_writes_nothing_when_the_report_is_invalid(tmp_path):
    rep = _hand_made()
    bad = rp.SimulationReport(**{**rep.__dict__, "fps": 0})
    with pytest.raises(InputError, match="invalid report at fps"):
        rp.write_report(tmp_path / "simulation.json", bad)
    assert list(tmp_path.iterdir()) == []
    rp.write_report(tmp_path / "simulation.json", rep)
    assert rp.load_report(tmp_path / "simulation.json") == rep


@pytest.mark.bpy
def test_the_real_p08_report_validates_and_reads_back(p08_simulated):
    doc = p08_simulated.report  # pipeline.simulate(...).to_json(): what simulation.json holds
    rp.validate(doc, "p08 simulation.json")
    rep = rp.simulation_from_json(doc)
    assert rep.to_json() == doc
    (p08,) = rep.plies
    assert p08.ply == "P08" and p08.deviation_rms_mm is not None and p08.drape is not None
    assert doc["plies"]["P08"]["verdict"] == ("ok" if not doc["plies"]["P08"]["reasons"] else "FAIL")
    assert doc["heatmap"].endswith("heat.png") and doc["blend"].endswith("scene.blend")


@pytest.mark.bpy
@pytest.mark.slow
def test_the_motion_check_writes_a_schema_valid_report(p08_plan_file, tmp_path):
    out = tmp_path / "motion.json"
    r = subprocess.run(
        [sys.executable, "-m", "plyteam.plyteam_addon.sim.batch", str(p08_plan_file), "--robots-only",
         "--substeps", "2", "--report", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    written = json.loads(out.read_text())
    rp.validate(written, str(out))
    assert written == json.loads(r.stdout.strip().splitlines()[-1])  # the file and the child's last line
    rep = rp.load_report(out)
    assert isinstance(rep, rp.MotionReport) and rep.substeps == 2
    assert rep.sample_s == pytest.approx(written["time_scale"] / written["fps"] / 2, abs=1e-6)
    assert rep.ok is (not rep.collisions)
    with pytest.raises(InputError, match="a motion-check report"):
        rp.simulation_from_json(written, str(out))


def _jobs_report() -> rp.SimulationReport:
    """A job-split run of P1, P2 over P1 and P4, whose bake failed (and P2's did not wait for it)."""
    rep = _hand_made()
    jobs = rp.JobsRun(
        workers=2,
        scheduler=None,
        wall_s=100.0,
        critical_path_s=80.0,
        critical_path=("bake:P1", "bake:P2", "checks"),
        critical_path_measured=True,
        projected_s={"1": 130.0, "2": 85.0, "16": 80.0, "64": 80.0},
        durations_s={"bake:P1": 40.0, "bake:P2": 30.0, "checks": 10.0},
        bakes=(
            rp.BakeJob("P1", (), (1, 40), {"bake_s": 35.0}),
            rp.BakeJob("P2", ("P1",), (20, 60), {"bake_s": 25.0}),
            rp.BakeJob("P4", (), (5, 30), None, "bake of ply P4 failed: exit -9"),
        ),
        failed={"bake:P4": "bake of ply P4 failed: exit -9"},
    )
    return rp.SimulationReport(
        **{
            **rep.__dict__,
            "failed_plies": (rp.FailedPly("P4", "bake job: bake of ply P4 failed: exit -9"),),
            "flagged": (*rep.flagged, "ply P4: bake job: bake of ply P4 failed: exit -9"),
            "jobs": jobs,
            "cloth_calibrated": False,
        }
    )


def test_a_job_split_reports_jobs_and_failed_plies_are_typed_and_read_back_equal():
    rep = _jobs_report()
    doc = rep.to_json()
    rp.validate(doc)
    # by hand: P1..P3 measured (P2, P3 fail) and P4 failed: 4 plies, 3 failing; the mean is of P1, P2
    assert (doc["summary"]["plies"], doc["summary"]["plies_failed"]) == (4, 3)
    assert doc["summary"]["deviation_rms_mm_mean"] == 4.0
    assert doc["plies"]["P4"] == {
        "verdict": "failed",
        "reasons": ["bake job: bake of ply P4 failed: exit -9"],
    }
    assert doc["jobs"]["bakes"]["P2"] == {
        "waits_for": ["P1"],
        "frames": [20, 60],
        "timings_s": {"bake_s": 25.0},
    }
    assert doc["jobs"]["bakes"]["P4"]["failed"].endswith("exit -9") and doc["cloth_calibrated"] is False
    back = rp.simulation_from_json(json.loads(json.dumps(doc)))
    assert back == rep
    assert back.failed_plies[0].verdict is Verdict.FAILED and [p.ply for p in back.plies] == [
        "P1",
        "P2",
        "P3",
    ]
    # an older report (no jobs, no cloth_calibrated key) reads as a calibrated monolithic run
    old = _hand_made().to_json()
    del old["cloth_calibrated"]
    assert rp.simulation_from_json(old) == _hand_made()


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (lambda d: d["plies"]["P4"].update(reasons=[]), "plies/P4/reasons"),  # failed without its error
        (lambda d: d["plies"]["P4"].update(sag_mm=1.0), "plies/P4"),  # a failed ply measured nothing
        (lambda d: d["jobs"].pop("critical_path_s"), "jobs"),
        (lambda d: d["jobs"]["bakes"]["P4"].pop("failed"), "jobs/bakes/P4"),  # neither timings nor error
        (lambda d: d["jobs"]["projected_s"].update(many=3.0), "jobs/projected_s"),
        (lambda d: d["jobs"]["durations_s"].update(checks=float("-1")), "jobs/durations_s/checks"),
        (lambda d: d.update(cloth_calibrated="no"), "cloth_calibrated"),
    ],
)
def test_the_schema_refuses_a_broken_jobs_section_naming_where(change, where):
    doc = copy.deepcopy(_jobs_report().to_json())
    change(doc)
    with pytest.raises(InputError) as err:
        rp.validate(doc, "sim.json")
    assert str(err.value).startswith(f"sim.json: invalid report at {where}"), str(err.value)


def _replay_report() -> rp.SimulationReport:
    """The hand-made report as a ``--program`` run: R1 at half speed, R-2 blocked twice for 7.25 s."""
    replay = rp.Replay(
        program="/x/plan.programs",
        override_percent={"R1": 50.0, "R-2": 100.0},
        makespan_s=45.5,
        plan_makespan_s=35.0,
        waits={"R1": rp.HandshakeWaits(0, 0.0), "R-2": rp.HandshakeWaits(2, 7.25)},
        points_from_plan_deg=0.00004,
    )
    return rp.SimulationReport(**{**_hand_made().__dict__, "replay": replay})


def test_a_replay_block_is_typed_dumped_as_it_was_and_read_back_equal():
    rep = _replay_report()
    doc = rep.to_json()
    rp.validate(doc)
    assert doc["replay"] == {
        "program": "/x/plan.programs",
        "override_percent": {"R1": 50.0, "R-2": 100.0},
        "makespan_s": 45.5,
        "plan_makespan_s": 35.0,
        "waits": {"R1": {"handshakes": 0, "blocked_s": 0.0}, "R-2": {"handshakes": 2, "blocked_s": 7.25}},
        "points_from_plan_deg": 0.00004,
    }
    back = rp.simulation_from_json(json.loads(json.dumps(doc)))
    assert back == rep and back.replay.waits["R-2"] == rp.HandshakeWaits(2, 7.25)
    assert back.replay.longer_percent == pytest.approx(30.0)  # 45.5 / 35 = 1.3
    assert (
        "replay" not in _hand_made().to_json()
        and rp.simulation_from_json(_hand_made().to_json()).replay is None
    )


def test_the_simulate_summary_line_reads_the_typed_replay():
    from plyteam.plyteam_addon.sim.batch import replay_lines

    assert replay_lines(_replay_report()) == [
        "replay of the programs in /x/plan.programs (override R1 50 %, R-2 100 %): makespan 45.50 s "
        "(plan 35.00 s, +30.00 %), blocked R1 0.00 s in 0, R-2 7.25 s in 2 handshake waits"
    ]
    assert replay_lines(_hand_made()) == []


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (lambda d: d["replay"]["override_percent"].update(R1=0.0), "replay/override_percent/R1"),
        (lambda d: d["replay"]["override_percent"].update(R1=150.0), "replay/override_percent/R1"),
        (lambda d: d["replay"]["waits"]["R-2"].pop("blocked_s"), "replay/waits/R-2"),
        (lambda d: d["replay"]["waits"]["R-2"].update(handshakes=1.5), "replay/waits/R-2/handshakes"),
        (lambda d: d["replay"].pop("points_from_plan_deg"), "replay"),
        (lambda d: d["replay"].update(makespan=1.0), "replay"),  # misspelt key
    ],
)
def test_the_schema_refuses_a_broken_replay_block_naming_where(change, where):
    doc = copy.deepcopy(_replay_report().to_json())
    change(doc)
    with pytest.raises(InputError) as err:
        rp.validate(doc, "sim.json")
    assert str(err.value).startswith(f"sim.json: invalid report at {where}"), str(err.value)
