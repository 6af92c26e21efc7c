"""Long robot programs (issue 21): one KRL module a trip called from the robot's main program, read back
through the calls, and fewer points where the motion is straight in joint space. Programs built by hand
on a KR 210 R2700-2, answers worked out by hand."""

from __future__ import annotations

from pathlib import Path

import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.execution import krl, parse, program, replay
from plyteam.core.execution.program import Dwell, Move, Output, Part, Point, Program, Publish
from plyteam.core.inputs.io_map import RobotIo, SignalRange
from plyteam.core.model.plan import Plan, PlanAction, Planner
from plyteam.core.robot.catalogue import KR210_R2700_2
from plyteam.core.robot.model import Track

HOME = (0.0, -90.0, 90.0, 0.0, 45.0, 0.0, 0.0)


def _axes(a1: float, a2: float = -90.0) -> tuple[float, ...]:
    return (a1, a2, 90.0, 0.0, 45.0, 0.0, 0.0)


def _prog(steps, points) -> Program:
    return Program(
        "R1",
        KR210_R2700_2,
        Track(0.0, 6000.0, 500.0, 1000.0),
        RobotIo({"R1.G1": 1}, SignalRange(101, 108), {}),
        HOME,
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        tuple(points),
        tuple(steps),
    )


def _three_plies() -> Program:
    # plies A, B, C, two points each, 1 s a move: A's grip at P1 (1 s) and release at P2 (2 s); B dwells
    # 0.5 s first, so its points are reached at 3.5 and 4.5 s; C's at 5.5 and 6.5 s
    pts = [Point(f"P{k}", _axes(10.0 * k)) for k in range(1, 7)]
    steps = [
        Move("P1", 1.0),
        Output(1, True, "R1.G1"),
        Publish(1),
        Move("P2", 1.0),
        Output(1, False, "R1.G1"),
        Publish(2),
        Dwell(0.5),
        Move("P3", 1.0),
        Publish(3),
        Move("P4", 1.0),
        Publish(4),
        Move("P5", 1.0),
        Publish(5),
        Move("P6", 1.0),
        Publish(6),
    ]
    return _prog(steps, pts)


def _act(kind: str, ply: str, robot: str, start_s: float) -> PlanAction:
    return PlanAction(kind, ply, (robot,), (), start_s, start_s)


# the plan's lane of R1: a trip starts at a pick after anything but a pick (B's pick at 2.0 s: after P2,
# reached at 2.0 s; C's at 4.5 s: after P4)
PLAN = Plan(
    "plyteam.plan/2",
    "traditional",
    4.5,
    ("R1", "R2"),
    ("A", "B", "C", "X"),
    (),
    (
        _act("pick", "A", "R1", 0.0),
        _act("place", "A", "R1", 0.6),
        _act("return", "A", "R1", 1.8),
        _act("pick", "B", "R1", 2.0),
        _act("place", "B", "R1", 3.6),
        _act("pick", "C", "R1", 4.5),
        _act("pick", "X", "R2", 1.0),
    ),
    Planner(),
)


def _split() -> Program:
    prog = _three_plies()
    return program.split(prog, program.trip_starts(PLAN, "R1"), krl.module_name("R1"))


def _write(prog: Program, folder: Path) -> dict[str, str]:
    files = krl.files(prog, "hand")
    assert krl.check_files(files, "PLY_R1", prog.model, prog.track) == []
    for name, text in files.items():
        (folder / name).write_text(text)
    return files


def _body(text: str) -> list[str]:
    return [ln.split(";")[0].strip() for ln in text.splitlines()]


def test_three_plies_are_three_modules_called_in_order(tmp_path):
    assert program.trip_starts(PLAN, "R1") == [(0.0, ("A",)), (2.0, ("B",)), (4.5, ("C",))]
    prog = _split()
    assert prog.parts == (
        Part("PLY_R1_A", ("A",), 0),
        Part("PLY_R1_B", ("B",), 6),  # from B's dwell on
        Part("PLY_R1_C", ("C",), 11),  # from the move to P5 on
    )
    files = _write(prog, tmp_path)
    assert sorted(files) == [f"PLY_R1{m}.{x}" for m in ("", "_A", "_B", "_C") for x in ("dat", "src")]
    main = _body(files["PLY_R1.src"])
    i = main.index("PLY_VEL(100)")
    assert main[i + 1 : i + 5] == ["PLY_R1_A()", "PLY_R1_B()", "PLY_R1_C()", "END"]
    assert not any(s.startswith("SPTP") for s in main)  # the motion is in the modules
    # each module: its own DEF, signals, points, outputs and counter
    a = _body(files["PLY_R1_A.src"])
    assert a[2] == "DEF PLY_R1_A()" and "SIGNAL PROGRESS $OUT[101] TO $OUT[108]" in a
    assert [s for s in a if s.startswith(("SPTP", "TRIGGER"))] == [
        "TRIGGER WHEN PATH = 0 DELAY = 0 DO $OUT[1] = TRUE PRIO = -1",
        "TRIGGER WHEN PATH = 0 DELAY = 0 DO PROGRESS = 1 PRIO = -1",
        "SPTP XP1",
        "TRIGGER WHEN PATH = 0 DELAY = 0 DO $OUT[1] = FALSE PRIO = -1",
        "TRIGGER WHEN PATH = 0 DELAY = 0 DO PROGRESS = 2 PRIO = -1",
        "SPTP XP2",
    ]
    b = _body(files["PLY_R1_B.src"])
    assert [x for x in b if x and not x.startswith(("&", "DEF", "SIGNAL"))][0] == "WAIT SEC 0.5"
    decl = {n: [s.split("=")[0] for s in _body(t) if s.startswith("DECL E6AXIS")] for n, t in files.items()}
    assert decl["PLY_R1_A.dat"] == ["DECL E6AXIS XP1", "DECL E6AXIS XP2"]
    assert decl["PLY_R1_C.dat"] == ["DECL E6AXIS XP5", "DECL E6AXIS XP6"]
    assert decl["PLY_R1.dat"] == ["DECL E6AXIS XHOME"]
    # read back through the calls: the same steps, parts and timing
    read = parse.read_programs(tmp_path)["R1"]
    assert read.steps == prog.steps and read.parts == prog.parts
    assert {p.name: p.axes for p in read.points} == {p.name: p.axes for p in prog.points}
    r = replay.run({"R1": read})["R1"]
    assert r.published == pytest.approx({1: 1.0, 2: 2.0, 3: 3.5, 4: 4.5, 5: 5.5, 6: 6.5})
    assert r.outputs == [(pytest.approx(1.0), "R1.G1", True), (pytest.approx(2.0), "R1.G1", False)]


def test_a_missing_module_is_refused_by_the_reader_and_the_checker_in_one_line(tmp_path):
    prog = _split()
    files = _write(prog, tmp_path)
    (tmp_path / "PLY_R1_B.src").unlink()
    with pytest.raises(InputError) as e:
        parse.read_programs(tmp_path)
    line = next(i for i, s in enumerate(files["PLY_R1.src"].splitlines(), 1) if s.startswith("PLY_R1_B()"))
    assert (
        str(e.value)
        == f"{tmp_path}/PLY_R1.src:{line}: calls PLY_R1_B() but PLY_R1_B.src is not in {tmp_path}"
    )
    # a module left from another export (no program calls it) is refused too, naming the file
    (tmp_path / "PLY_R1_B.src").write_text(files["PLY_R1_B.src"])
    (tmp_path / "PLY_R1_Z.src").write_text(files["PLY_R1_C.src"])
    (tmp_path / "PLY_R1_Z.dat").write_text(files["PLY_R1_C.dat"])
    with pytest.raises(InputError, match=r"PLY_R1_Z.src: a module no program in .* calls"):
        parse.read_programs(tmp_path)
    del files["PLY_R1_B.src"]
    found = krl.check_files(files, "PLY_R1", prog.model, prog.track)
    assert [str(f) for f in found] == [
        f"PLY_R1.src:{line}: calls PLY_R1_B() but PLY_R1_B.src or PLY_R1_B.dat is not written"
    ]


def test_the_checker_applies_the_budget_per_file_and_finds_bad_calls(tmp_path, monkeypatch):
    prog = _split()
    files = krl.files(prog, "hand")
    sizes = {n: len(t.splitlines()) for n, t in files.items()}
    # a budget the largest module exceeds: that file, and only it, is over
    monkeypatch.setattr(krl, "LINE_BUDGET", max(sizes.values()) - 1)
    over = [f for f in krl.check_files(files, "PLY_R1", prog.model, prog.track) if "budget" in f.problem]
    assert {f.file for f in over} == {n for n, k in sizes.items() if k == max(sizes.values())}
    monkeypatch.setattr(krl, "LINE_BUDGET", 60_000)
    # a module whose DEF is another name is not what KSS calls; a module nobody calls is stale
    bad = dict(files)
    bad["PLY_R1_C.src"] = bad["PLY_R1_C.src"].replace("DEF PLY_R1_C()", "DEF OTHER()")
    bad["PLY_R1_D.src"], bad["PLY_R1_D.dat"] = files["PLY_R1_C.src"], files["PLY_R1_C.dat"]
    problems = [str(f) for f in krl.check_files(bad, "PLY_R1", prog.model, prog.track)]
    assert problems == [
        "PLY_R1_C.src:1: PLY_R1_C() is called but PLY_R1_C.src neither starts with DEF PLY_R1_C nor has "
        "GLOBAL DEF PLY_R1_C",
        "PLY_R1_D.src:1: a module PLY_R1.src does not call",
    ]
    # GLOBAL DEF makes it callable by that name
    bad["PLY_R1_C.src"] = files["PLY_R1_C.src"].replace(
        "DEF PLY_R1_C()", "DEF OTHER()\nEND\nGLOBAL DEF PLY_R1_C()"
    )
    del bad["PLY_R1_D.src"], bad["PLY_R1_D.dat"]
    assert not any("called" in str(f) for f in krl.check_files(bad, "PLY_R1", prog.model, prog.track))
    # a module's motion runs under the main program's speed: without it, "without a speed"
    no_speed = dict(
        files, **{"PLY_R1.src": files["PLY_R1.src"].replace("PLY_VEL(100)", "").replace("PLY_VEL(10)", "")}
    )
    found = [str(f) for f in krl.check_files(no_speed, "PLY_R1", prog.model, prog.track)]
    assert any(f.startswith("PLY_R1_A.src:") and "without a speed" in f for f in found)


def _run(a1s, seconds, a2s=None) -> Program:
    a2s = a2s or [-90.0] * len(a1s)
    pts = [Point(f"P{k}", _axes(a, b)) for k, (a, b) in enumerate(zip(a1s, a2s, strict=True), 1)]
    return _prog([Move(p.name, s) for p, s in zip(pts, seconds, strict=True)], pts)


def test_a_collinear_run_of_five_points_is_merged_to_two():
    # HOME (A1 0) and P1..P4 at A1 10, 20, 30, 40, 1 s apart: 10 deg/s throughout: one segment of 4 s
    m = program.merged(_run([10, 20, 30, 40], [1, 1, 1, 1]))
    assert m.steps == (Move("P4", 4.0),) and [p.name for p in m.points] == ["P4"]
    # 0.0009 deg off the line (within 0.001) still merges; 0.0011 deg does not
    m = program.merged(_run([10, 20, 30, 40], [1, 1, 1, 1], [-90, -90.0009, -90, -90]))
    assert m.steps == (Move("P4", 4.0),)
    m = program.merged(_run([10, 20, 30, 40], [1, 1, 1, 1], [-90, -90.0011, -90, -90]))
    # P2 off the line is kept; P1 and P3 are 0.00055 deg from the lines HOME-P2 and P2-P4: merged
    assert m.steps == (Move("P2", 2.0), Move("P4", 2.0))


def test_a_kinked_run_keeps_its_corner_and_a_speed_change_keeps_its_point():
    # a kink in joint space at P2: A1 goes on, A2 turns back (0 -> -10 -> -20, then -10, 0)
    kink = program.merged(_run([10, 20, 30, 40], [1, 1, 1, 1], [-100, -110, -100, -90]))
    assert kink.steps == (Move("P2", 2.0), Move("P4", 2.0))
    # the same straight path, 10 deg/s to P2 and 20 deg/s after it: P2 is kept
    speed = program.merged(_run([10, 20, 40, 60], [1, 1, 1, 1]))
    assert speed.steps == (Move("P2", 2.0), Move("P4", 2.0))
    # a progress count at P2 keeps it although the run is straight
    pts = [Point(f"P{k}", _axes(10.0 * k)) for k in range(1, 5)]
    steps = [Move("P1", 1.0), Move("P2", 1.0), Publish(1), Move("P3", 1.0), Move("P4", 1.0)]
    kept = program.merged(_prog(steps, pts))
    assert kept.steps == (Move("P2", 2.0), Publish(1), Move("P4", 2.0))


def test_each_run_of_moves_starts_where_the_last_move_before_it_ended():
    """Runs of moves split by other steps merge each on its own, the first from HOME and every later
    one from the last point before it: HOME (A1 0), P1 10, P2 20 | output | P3 30, P4 40 | dwell |
    P5 50 at 1 s a move, 10 deg/s throughout, merge to P2 (2 s), P4 (2 s) and P5 (1 s); a second run
    taken from HOME would see 30 deg/s into P3 and keep it. A program without moves is left as it is."""
    pts = [Point(f"P{k}", _axes(10.0 * k)) for k in range(1, 6)]
    moves = [Move(p.name, 1.0) for p in pts]
    steps = [Dwell(0.5), *moves[:2], Output(1, True, "R1.G1"), *moves[2:4], Dwell(2.0), moves[4]]
    m = program.merged(_prog(steps, pts))
    assert m.steps == (
        Dwell(0.5),
        Move("P2", 2.0),
        Output(1, True, "R1.G1"),
        Move("P4", 2.0),
        Dwell(2.0),
        Move("P5", 1.0),
    )
    assert [p.name for p in m.points] == ["P2", "P4", "P5"]
    # P3 0.0011 deg off the line P2-P4 (A2) is kept; its run's first point is still P2's
    off = [*pts[:2], Point("P3", _axes(30.0, -90.0011)), *pts[3:]]
    m = program.merged(_prog(steps, off))
    assert m.steps[3:5] == (Move("P3", 1.0), Move("P4", 1.0))
    assert program.merged(_prog([Dwell(1.0)], [])).steps == (Dwell(1.0),)


@pytest.mark.slow
def test_the_table_handshake_plan_split_into_trips_replays_as_one_file(tmp_path):
    """``plyteam export --split trip`` of the two-robot plan (one trip each: K1 by R1, K4 by R2): a main
    program and one module each, read back through the calls to the same steps and the same replay as
    the one-file export (the handshake R2 waits on before it leaves its park: R1's point 5)."""
    import subprocess
    import sys

    plan = Path(__file__).resolve().parent / "data" / "kr210_cell" / "table_handshake.plan.json"
    outs = {}
    for split in ("trip", "none"):
        outs[split] = tmp_path / split
        r = subprocess.run(
            [sys.executable, "-m", "plyteam.core", "export", str(plan), "--out", str(outs[split]), "--force"]
            + ["--format", "krl", "--split", split],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in outs["trip"].iterdir())
    assert names == [f"PLY_{m}.{x}" for m in ("R1", "R1_K1", "R2", "R2_K4") for x in ("dat", "src")]
    main = _body((outs["trip"] / "PLY_R2.src").read_text())
    assert main[main.index("PLY_VEL(100)") + 1 : main.index("PLY_VEL(100)") + 3] == ["PLY_R2_K4()", "END"]
    assert "WAIT FOR PEER_R1 >= 5" in _body((outs["trip"] / "PLY_R2_K4.src").read_text())
    split, whole = parse.read_programs(outs["trip"]), parse.read_programs(outs["none"])
    for rid in ("R1", "R2"):
        assert split[rid].steps == whole[rid].steps and len(split[rid].parts) == 1
        assert {p.name: p.axes for p in split[rid].points} == {p.name: p.axes for p in whole[rid].points}
    a, b = replay.run(split, {"R1": 0.1}), replay.run(whole, {"R1": 0.1})
    for rid in ("R1", "R2"):
        assert a[rid].published == b[rid].published and a[rid].waits == b[rid].waits


def test_handshake_counts_are_the_progress_points_each_peer_had_reached():
    """Per peer, the count of its progress points (the first time is its start, not counted) at or before
    each start time, worked out by hand; a point reached at the very start time counts (within 1 us)."""
    from plyteam.core.execution.program import handshake_counts

    times = {"R1": [0.0, 2.0, 5.0], "R2": [0.0, 1.0, 4.0, 9.0], "R3": [0.0]}
    got = handshake_counts(times, "R1", [0.0, 0.5, 1.0, 3.9999995, 8.9, 9.0, 20.0])
    assert got == {"R2": [0, 0, 1, 2, 2, 3, 3], "R3": [0, 0, 0, 0, 0, 0, 0]}
