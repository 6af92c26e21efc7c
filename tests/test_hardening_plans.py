"""`plyteam simulate` trusts no plan: schema, the plan's own rules and the independent schedule check run
before Blender starts, each refusal one line naming the first broken rule; videos over --max-frames refused."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.checks.plan_check import verify
from plyteam.core.cli.main import main
from plyteam.core.model.kinds import ActionKind
from plyteam.core.model.plan import load_plan, read_plan

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "samples" / "semicylinder" / "plybook.json"


@pytest.fixture(scope="module")
def good_plan(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    assert (
        main(
            [
                "plan",
                "--no-verify",
                "--no-workspace-model",
                str(SAMPLE),
                "--approach",
                "traditional",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    return out, json.loads(out.read_text())


def _first(doc: dict, kind: str) -> dict:
    return next(a for a in doc["actions"] if a["kind"] == kind)


def _overlap(doc: dict) -> None:
    robot = doc["actions"][0]["robots"][0]
    lane = sorted((a for a in doc["actions"] if robot in a["robots"]), key=lambda a: a["start_s"])
    k = next(i for i, a in enumerate(lane) if a["kind"] == "return")
    nxt = next(a for a in lane[k + 1 :] if a["kind"] == "pick")
    nxt["start_s"] = lane[k]["start_s"]  # the next pick starts while the robot is still returning


def _picked_twice(doc: dict) -> None:
    doc["actions"].append(copy.deepcopy(_first(doc, "pick")))


def _cycle(doc: dict) -> None:
    a, b = doc["precedence"][0]
    doc["precedence"].append([b, a])


def _pose(doc: dict, kind: str) -> dict:
    """The first grip (pick) or drop (place) of the plan's first action of ``kind``."""
    return _first(doc, kind)["grips" if kind == "pick" else "drops"][0]


def _axis_beyond(doc: dict) -> None:
    place = _first(doc, "place")
    robot = next(iter(place["axis"]))
    place["axis"][robot]["to_mm"] = 7000.0  # the sample cell's axes run 0..6000 mm


MUTATIONS = {
    "ends before it starts": (
        lambda d: _first(d, "place").update(end_s=_first(d, "place")["start_s"] - 1),
        "do not run forwards",
    ),
    "overlapping actions of one robot": (_overlap, "overlaps"),
    "ply picked twice": (_picked_twice, "picked twice"),
    "unknown robot": (
        lambda d: _first(d, "pick").update(robots=["R9"]),
        "robot R9 is not one of the plan's robots",
    ),
    "unknown ply": (
        lambda d: _first(d, "pick").update(ply="Z99"),
        "ply 'Z99' is not one of the plan's plies",
    ),
    "null ply": (lambda d: _first(d, "place").update(ply=None), "ply None is not one of the plan's plies"),
    "precedence cycle": (_cycle, "precedence"),
    "option 10^6": (
        lambda d: [a.update(option=10**6) for a in d["actions"] if a["ply"] == d["plies"][0]],
        "option 1000000",
    ),
    "all-zero times": (
        lambda d: [a.update(start_s=0.0, end_s=0.0) for a in d["actions"]] and d.update(makespan_s=0.0),
        "fails the schedule check",
    ),
    "makespan 1e9": (lambda d: d.update(makespan_s=1e9), "is not the end of the last action"),
    "ply missing": (
        lambda d: d.update(actions=[a for a in d["actions"] if a["ply"] != d["plies"][0]]),
        "is never picked",
    ),
    "negative option": (lambda d: _first(d, "pick").update(option=-1), "invalid plan at actions/"),
    # every field the simulation reads (core/motion/layout.py, timeline.py), in its range
    "grip uv 1e9": (lambda d: _pose(d, "pick").update(uv_mm=[1e9, 1e9]), "grips/0/uv_mm"),
    "grip uv off its ply": (
        lambda d: _pose(d, "pick").update(uv_mm=[9000.0, 9000.0]),
        "outside the flat pattern",
    ),
    "grip position 1e12": (lambda d: _pose(d, "pick").update(position_mm=[1e12, 0.0, 0.0]), "position_mm"),
    "drop out of reach": (
        lambda d: _pose(d, "place").update(position_mm=[30000.0, 0.0, 900.0]),
        "beyond the reach of robot",
    ),
    "pick with grips []": (lambda d: _first(d, "pick").update(grips=[]), "grips: [] should be non-empty"),
    "pick without grips": (lambda d: _first(d, "pick").pop("grips"), "'grips' name gripper(s) none"),
    "grip of another gripper": (
        lambda d: _pose(d, "pick").update(gripper="R9.G9"),
        "'grips' name gripper(s)",
    ),
    "drop normal of length 2": (
        lambda d: _pose(d, "place").update(normal=[0.0, 0.0, 2.0]),
        "not a unit vector",
    ),
    "grip direction zero": (
        lambda d: _pose(d, "pick").update(direction=[0.0, 0.0, 0.0]),
        "not a unit vector",
    ),
    "grip angle 1000": (lambda d: _pose(d, "pick").update(angle_deg=1000.0), "angle_deg"),
    "drop bend radius -5": (lambda d: _pose(d, "place").update(bend_radius_mm=-5.0), "bend_radius_mm"),
    # keys the schema allows on a pose but its type does not keep: still held to their range
    "drop angle 1000": (lambda d: _pose(d, "place").update(angle_deg=1000.0), "drops[0]: 'angle_deg' 1000.0"),
    "grip bend radius -5": (
        lambda d: _pose(d, "pick").update(bend_radius_mm=-5.0),
        "grips[0]: 'bend_radius_mm' -5.0",
    ),
    "carriage beyond its axis": (_axis_beyond, "outside its linear axis"),
    "times as strings": (lambda d: _first(d, "pick").update(start_s="0"), "invalid plan at actions/"),
}


def _simulate(
    tmp_path: Path, doc: dict | None, capsys, text: str | None = None, *extra: str
) -> tuple[int, str]:
    plan = tmp_path / "plan.json"
    plan.write_text(text if text is not None else json.dumps(doc))
    code = main(["simulate", str(plan), "--few-plies", "--out", str(tmp_path / "v.avi"), *extra])
    err = capsys.readouterr().err
    return code, err


def _refused(code: int, err: str, needle: str | None) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    if needle:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.mark.slow
def test_the_planners_plan_passes_the_check(good_plan):
    path, _doc = good_plan
    verify(load_plan(path), path)


@pytest.mark.slow
def test_the_typed_plan_gets_the_same_check_and_the_same_line(good_plan):
    path, doc = good_plan
    typed = read_plan(path)
    assert verify(typed, path).plies == verify(load_plan(path), path).plies
    bad = copy.deepcopy(doc)
    _pose(bad, "place")["normal"] = [0.0, 0.0, 2.0]
    with pytest.raises(InputError) as raw:
        verify(bad, path)
    place = next(a for a in typed.actions if a.kind is ActionKind.PLACE)
    wrong = replace(place, drops=(replace(place.drops[0], normal=(0.0, 0.0, 2.0)), *place.drops[1:]))
    with pytest.raises(InputError) as made:
        verify(replace(typed, actions=tuple(wrong if a is place else a for a in typed.actions)), path)
    assert str(made.value) == str(raw.value)
    assert "drops[0]: 'normal' [0.0, 0.0, 2.0] is not a unit vector" in str(raw.value)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(MUTATIONS))
def test_mutated_plan_is_refused_before_blender_starts(tmp_path, good_plan, capsys, monkeypatch, case):
    import subprocess

    def no_child(*args, **kwargs):
        raise AssertionError(f"the Blender child was started: {args[0] if args else kwargs}")

    monkeypatch.setattr(subprocess, "Popen", no_child)
    path, doc = good_plan
    doc = copy.deepcopy(doc)
    doc["plybook"] = str(SAMPLE)
    doc["cell"] = str(SAMPLE.parent / "cell.json")
    mutate, needle = MUTATIONS[case]
    mutate(doc)
    code, err = _simulate(tmp_path, doc, capsys)
    _refused(code, err, needle)
    assert not (tmp_path / "v.avi").exists() and not (tmp_path / "simulation.json").exists()


@pytest.mark.parametrize(
    "text, needle",
    [
        ('{"schema": "plyteam.plan/1", "makespan_s": NaN}', "NaN is not a number"),
        ('{"schema": "plyteam.plan/1", "makespan_s": 1e400}', "out of the range of a float"),
        ('{"schema": "plyteam.plan/1", "x": ' + "[" * 3000 + "]" * 3000 + "}", "nested deeper"),
        ('{"schema": "plyteam.plan/1", "makespan_s": ' + "7" * 4400 + "}", "beyond 64 bits"),
    ],
)
def test_hostile_plan_text_is_refused(tmp_path, capsys, text, needle):
    code, err = _simulate(tmp_path, None, capsys, text)
    _refused(code, err, needle)


@pytest.mark.slow
def test_video_over_the_frame_limit_is_refused(tmp_path, good_plan, capsys):
    _path, doc = good_plan
    doc = dict(doc, plybook=str(SAMPLE), cell=str(SAMPLE.parent / "cell.json"))
    code, err = _simulate(tmp_path, doc, capsys, None, "--max-frames", "10")
    line = _refused(code, err, "over the limit of 10")
    assert "--max-frames" in line


@pytest.mark.parametrize(
    "flag, value",
    [
        ("--fps", "0"),
        ("--time-scale", "nan"),
        ("--time-scale", "-1"),
        ("--samples", "0"),
        ("--max-frames", "0"),
        ("--cloth-step-ms", "0"),
        ("--cloth-step-ms", "nan"),
        ("--frame-end", "-5"),
    ],
)
def test_simulate_options_out_of_range(tmp_path, good_plan, capsys, flag, value):
    path, _doc = good_plan
    code = main(["simulate", str(path), flag, value])
    _refused(code, capsys.readouterr().err, flag)
