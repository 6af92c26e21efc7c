"""A robot carrying two plies (two plies per trip), simulated and measured in the baked scene.

The sample is planned with ``--two-per-trip``; its first trip (the robot picks A, picks B with its other
gripper while A stays on the first, drapes A, moves from A's drop to B's and drapes B) is simulated on
its own. Measured frame by frame in the baked scene, not taken from the timeline: while B is picked, A's
pinned footprint stays on its pad and A hangs clear of the table and of B; at each release the pad is
on its ply's drop; both plies settle on the mould (deviation from their own targets, reported); the
second pick brings no robot into the table.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from plyteam.core.model.sim_options import SimOptions  # noqa: E402
from plyteam.core.motion.layout import contact_frame, load_layout  # noqa: E402
from plyteam.core.motion.rig import STACK_M, flange_and_grippers  # noqa: E402
from plyteam.core.motion.timeline import Waypoint, ply_events  # noqa: E402
from plyteam.core.planning.run import plan_plybook  # noqa: E402
from plyteam.plyteam_addon.sim import pipeline  # noqa: E402
from sim_plans import SAMPLE, make_plan, trip_plan  # noqa: E402

pytestmark = pytest.mark.bpy


def _world(name: str, dg) -> np.ndarray:
    return np.array(bpy.data.objects[name].evaluated_get(dg).matrix_world)


@pytest.fixture(scope="module")
def trip(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("trip")
    source = plan_plybook(
        SAMPLE, approach="optimal", time_limit_s=3, out=tmp / "full.json", target_gap=None, two_per_trip=True
    )
    first, second = trip_plan(source, tmp / "trip.json")
    info = pipeline.build_scene(tmp / "trip.json", SimOptions(few_plies=True, check_every=1))
    pipeline.bake(info)
    report = pipeline.run_checks(info).to_json()
    plan = info.layout.document.to_json()
    act = {(a["kind"], a["ply"]): a for a in plan["actions"]}
    picks = sorted((act[("pick", p)] for p in (first, second)), key=lambda a: a["start_s"])
    a_ply, b_ply = picks[0]["ply"], picks[1]["ply"]  # A is carried while B is picked
    rigs = {r.ply: r for r in info.ply_rigs}
    grippers = {g: n for r in info.rigs for g, n in r.grippers.items()}
    scene = bpy.data.scenes[info.scene]
    ga = act[("pick", a_ply)]["grippers"][0]
    grip_a = contact_frame(act[("pick", a_ply)]["grips"][0])
    flat_a = info.layout.ply(a_ply).flat
    feet = rigs[a_ply].footprints[ga]
    on_pad = np.linalg.inv(grip_a)[:3, :3] @ (flat_a[feet] - grip_a[:3, 3]).T  # footprint in the pad frame
    lo, hi = info.frame_of(picks[1]["start_s"]), info.frame_of(picks[1]["end_s"])
    m = {"pin_mm": 0.0, "above_table_mm": np.inf, "above_b_mm": np.inf, "frames": 0}
    for f in range(lo, hi + 1):
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        co_a = np.array([v.co for v in bpy.data.objects[rigs[a_ply].object].evaluated_get(dg).data.vertices])
        co_b = np.array([v.co for v in bpy.data.objects[rigs[b_ply].object].evaluated_get(dg).data.vertices])
        pad = _world(grippers[ga], dg)
        want = (pad[:3, :3] @ on_pad).T + pad[:3, 3]
        m["pin_mm"] = max(m["pin_mm"], 1000 * float(np.max(np.linalg.norm(co_a[feet] - want, axis=1))))
        m["above_table_mm"] = min(
            m["above_table_mm"], 1000 * float(co_a[:, 2].min() - info.layout.table.top_m)
        )
        # A above B wherever A is over B (horizontally within 30 mm of one of B's vertices)
        near = np.linalg.norm(co_a[:, None, :2] - co_b[None, :, :2], axis=2) < 0.03
        if near.any():
            top_b = np.where(near, co_b[None, :, 2], -np.inf).max(axis=1)
            over = near.any(axis=1)
            m["above_b_mm"] = min(m["above_b_mm"], 1000 * float((co_a[over, 2] - top_b[over]).min()))
        m["frames"] += 1
    release = {}
    for ply in (first, second):
        place = act[("place", ply)]
        scene.frame_set(info.frame_of(place["end_s"]))
        dg = bpy.context.evaluated_depsgraph_get()
        g = place["grippers"][0]
        drop = contact_frame(place["drops"][0])
        release[ply] = 1000 * float(np.linalg.norm(_world(grippers[g], dg)[:3, 3] - drop[:3, 3]))
    # each pad's descent onto its drop (from hovering over it to the contact, the plan's timing): how far
    # the pad strays from the straight line while the ply's middle touches the mould
    events = ply_events(info.layout, info.options.settle_s)
    descent = {}
    for ply in (first, second):
        g = act[("place", ply)]["grippers"][0]
        path = []
        for f in range(info.frame_of(events[ply].over), info.frame_of(events[ply].contact) + 1):
            scene.frame_set(f)
            path.append(_world(grippers[g], bpy.context.evaluated_depsgraph_get())[:3, 3])
        a, b = path[0], path[-1]
        off = [np.linalg.norm(np.cross(q - a, b - a)) / np.linalg.norm(b - a) for q in path]
        descent[ply] = 1000 * float(max(off))
    print(
        json.dumps({"trip": [first, second], "carried": a_ply, "measured": m, "pad_at_release_mm": release})
    )
    print("descent off its line mm", descent)
    print(json.dumps({p: report["plies"][p] for p in (first, second)}, default=str))
    print(json.dumps(report["collisions"]), report["max_ik_error_mm"], json.dumps(report["trips"]))
    return {
        "report": report,
        "m": m,
        "release": release,
        "descent": descent,
        "plies": (first, second),
        "b": b_ply,
        "a": a_ply,
    }


def test_the_carried_ply_stays_on_its_pad_and_clear_of_the_table_and_the_other_ply(trip):
    m = trip["m"]
    assert m["frames"] >= 5
    assert m["pin_mm"] < 3.0  # the vacuum holds A's footprint on its pad while the other pad picks B
    assert m["above_table_mm"] > 0.0  # A's lowest point never reaches the table top
    assert m["above_b_mm"] > 0.0  # nor B, wherever A is over it
    # the simulation's own report measures the same (sampled during the bake) and flags nothing
    [entry] = trip["report"]["trips"]
    assert (entry["carried"], entry["picked"]) == (trip["a"], trip["b"])
    assert entry["carried_above_table_mm"] == pytest.approx(m["above_table_mm"], abs=0.1)
    assert entry["carried_above_picked_mm"] == pytest.approx(m["above_b_mm"], abs=0.1)
    assert not [f for f in trip["report"]["flagged"] if "carried into" in f]


def test_the_ply_riding_along_stays_off_the_tool_while_the_other_is_draped(trip):
    [entry] = trip["report"]["trips"]
    assert entry["riding"] == trip["plies"][1]
    # resting on the tool a cloth is 3 mm (collision distance) off its 2 mm shell: well above that
    assert entry["riding_to_tool_mm"] > 10.0
    assert not [f for f in trip["report"]["flagged"] if "riding along" in f]


def test_each_ply_is_released_with_its_pad_on_its_drop(trip):
    for ply, dist in trip["release"].items():
        assert dist < 2.0, (ply, dist)
    assert max(trip["report"]["max_ik_error_mm"].values()) < 1.0


def test_each_pad_descends_onto_its_drop_on_a_straight_line(trip):
    # half the cell's 10 mm placement tolerance: a pad swinging more drags the ply it is laying
    for ply, off in trip["descent"].items():
        assert off < 5.0, (ply, off)


def test_both_plies_settle_on_the_mould_against_their_own_targets(trip):
    for ply in trip["plies"]:
        entry = trip["report"]["plies"][ply]
        assert entry["deviation_rms_mm"] is not None  # settled and measured against its own target
        assert entry["breakaway"] is False


def test_the_second_pick_brings_no_robot_into_the_table(trip):
    hits = [c for c in trip["report"]["collisions"] if "table" in c["between"] or "tool" in c["between"]]
    assert hits == []


def test_the_bar_follows_the_working_pad_and_the_carrying_pad_is_pulled_up_its_mast(tmp_path):
    make_plan(tmp_path / "plan.json", ["P07"], ["R2"], pair=False)
    robot = load_layout(tmp_path / "plan.json").robot("R2")
    pick = np.eye(4)
    pick[:3, 3] = (-1.7, 0.0, 0.9)
    held = np.eye(4)
    held[:3, 3] = pick[:3, 3] + (0.0, 0.9, 0.2)  # two slots along the bar, pulled up 0.2 m
    wp = Waypoint(0.0, 0.5, {"R2.G1": pick, "R2.G3": held}, {}, passive=("R2.G3",))
    flange, local = flange_and_grippers(robot, wp, robot.base_matrix(0.5))
    for g, want in wp.contacts.items():
        assert np.allclose(flange @ local[g], want)  # each pad exactly on its frame
    assert np.allclose(flange[:3, 0], (0, 0, -1))  # the approach axis is the working pad's: no lean
    assert local["R2.G1"][0, 3] == pytest.approx(STACK_M)  # the working pad a stack below the bar
    assert local["R2.G3"][0, 3] == pytest.approx(STACK_M - 0.2)  # the carrying one 0.2 m up its mast
    assert local["R2.G3"][1, 3] - local["R2.G1"][1, 3] == pytest.approx(0.9)  # in slot order along the bar
