"""Two plies per trip in the timeline (no bpy): what each gripper holds, where the carried ply rides.

A hand-made trip (tests/sim_plans.py ``hand_trip``): R2 picks P07 on G1, picks P08 on G2 while P07
stays held, places one, places the other from the first one's drop, returns once — in both orders.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.motion import carry
from plyteam.core.motion.layout import contact_frame, load_layout
from plyteam.core.motion.timeline import ply_events, robot_waypoints
from plyteam.core.report.gantt import trips, write_gantt
from sim_plans import hand_trip


def test_a_ply_hangs_at_most_as_far_as_its_pattern_reaches_beyond_the_pad():
    # a 0.4 x 0.3 m rectangle under a 0.6 x 0.15 m pad on its centre line: only the long edges hang,
    # (0.3 - 0.15) / 2 below the pad; with the pad at one short edge, the far corner is the farthest
    xs, ys = np.meshgrid(np.linspace(-0.2, 0.2, 21), np.linspace(-0.15, 0.15, 16))
    flat = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    pad = np.eye(4)
    assert carry.hang_m(flat, pad, 0.6, 0.15) == pytest.approx(0.075)
    pad[:3, 3] = (0.0, -0.15, 0.0)
    assert carry.hang_m(flat, pad, 0.1, 0.1) == pytest.approx(np.hypot(0.15, 0.25))


def test_a_hanging_ply_reaches_a_sphere_of_its_hang_around_the_pad():
    # pad disc of radius 0.3 at 0.5 m, the ply hangs at most 0.2 m beyond it (inextensible)
    pad = np.array([0.0, 0.0, 0.5])
    below = np.array([[0.1, 0.0, 0.2]])  # under the disc: the ply reaches 0.2 down, to 0.3
    assert carry.clearance(pad, 0.2, 0.3, below) == pytest.approx(0.1)
    side = np.array([[0.42, 0.0, 0.2]])  # 0.12 beyond the disc: reaches sqrt(0.2² - 0.12²) = 0.16 down
    assert carry.clearance(pad, 0.2, 0.3, side) == pytest.approx(0.5 - 0.16 - 0.2)
    far = np.array([[0.51, 0.0, 0.45]])  # beyond the disc and the hang: nothing reaches it
    assert carry.clearance(pad, 0.2, 0.3, far) == np.inf


def test_the_riding_pad_sits_along_the_bar_square_to_the_working_pad_and_up_its_normal():
    level = np.array([0.0, 0.0, 1.0])
    off = carry.offset((0.9, np.pi / 2, 0.2), level)
    assert np.allclose(off, (0.0, 0.9, 0.2))
    assert carry.state_of(off, level) == pytest.approx((0.9, np.pi / 2, 0.2))
    tilted = np.array([0.0, np.sin(0.6), np.cos(0.6)])  # a drop on a flank: the bar stays square to it
    off = carry.offset((0.9, 0.0, 0.2), tilted)
    assert float(off @ tilted) == pytest.approx(0.2) and np.linalg.norm(off - 0.2 * tilted) == pytest.approx(
        0.9
    )
    assert carry.offset((0.9, 0.0, 0.2), np.array([1.0, 0.0, 0.0])) is None  # a bar along the normal


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Per order of the two places: the plan, its layout and R2's waypoints (built once)."""
    out = {}
    for first in ("P07", "P08"):
        path = tmp_path_factory.mktemp(first) / "trip.json"
        doc = hand_trip(path, ("P07", "P08"), first)
        layout = load_layout(path)
        out[first] = (doc, layout, robot_waypoints(layout)["R2"])
    return out


def _hang(layout, doc, ply):
    pick = next(a for a in doc["actions"] if a["kind"] == "pick" and a["ply"] == ply)
    pad = next(g for g in layout.robot("R2").grippers if g.id == pick["grippers"][0])
    return carry.hang_m(layout.ply(ply).flat, contact_frame(pick["grips"][0]), pad.length_m, pad.width_m)


@pytest.mark.slow
@pytest.mark.parametrize("first_placed", ["P07", "P08"])
def test_the_first_ply_rides_beside_and_above_while_the_second_is_picked(built, first_placed):
    doc, layout, wps = built[first_placed]
    robot = layout.robot("R2")
    hang = _hang(layout, doc, "P07")
    lift = next(w for w in wps if w.label == "lift" and w.t == 5.5)  # P07 lifted on G1
    second = [w for w in wps if 5.5 < w.t < 11.0 or (w.t == 11.0 and w.label == "lift")]
    assert [w.label for w in second] == ["turn", "approach", "grip", "vacuum", "lift"]
    for w in second:
        a, b = w.contacts["R2.G1"], w.contacts["R2.G2"]
        assert w.passive == ("R2.G1",)
        assert np.allclose(a[:3, :3], lift.contacts["R2.G1"][:3, :3])  # P07 neither twists nor tilts
        # one bar, square to the working pad (level at the table): the slot distance apart horizontally,
        # the carrying pad pulled up its mast within the stroke
        assert np.linalg.norm(a[:2, 3] - b[:2, 3]) == pytest.approx(carry.SLOT_SPACING_M)
        assert 0 < a[2, 3] - b[2, 3] <= carry.STROKE_MAX_M
        assert float((a[:3, 3] - b[:3, 3]) @ -robot.facing) > 0  # on the robot's own side of the pick
        # P07's lowest possible point clears the level of P08's pad (on the table at the grip) and the table
        assert a[2, 3] - hang - b[2, 3] >= carry.CARRY_CLEAR_M - 1e-9
        assert a[2, 3] - hang - layout.table.top_m >= carry.CARRY_CLEAR_M - 1e-9
    grip = next(w for w in second if w.label == "grip")
    pick = next(x for x in doc["actions"] if x["kind"] == "pick" and x["ply"] == "P08")
    assert np.allclose(grip.contacts["R2.G2"], contact_frame(pick["grips"][0]))


@pytest.mark.parametrize("first_placed", ["P07", "P08"])
def test_each_gripper_releases_its_own_ply_on_its_drop_and_the_other_clears_the_tool(built, first_placed):
    doc, layout, wps = built[first_placed]
    places = {a["ply"]: a for a in doc["actions"] if a["kind"] == "place"}
    second_placed = next(p for p in places if p != first_placed)
    releases = [w for w in wps if w.label == "release"]
    assert [w.t for w in releases] == [26.0, 36.0]
    tool = layout.tool_vertices
    for w, ply in zip(releases, (first_placed, second_placed), strict=True):
        g = places[ply]["grippers"][0]
        other = next(x for x in w.contacts if x != g)
        assert np.allclose(w.contacts[g], contact_frame(places[ply]["drops"][0]))
        assert w.passive == (other,)
        # what rides along (the other ply at the first drop, nothing at the second) hangs clear of the
        # tool: no tool vertex within the ply's reach of the pad (a sphere of the hang around the pad's
        # disc, the fibre does not stretch) — checked here by brute force over sampled reach points
        p = w.contacts[other][:3, 3]
        hang = _hang(layout, doc, second_placed) if ply == first_placed else 0.0
        disc = 0.5 * np.hypot(0.6, 0.15)
        for v in tool[np.hypot(*(tool[:, :2] - p[:2]).T) < disc + hang]:
            rho = np.hypot(*(v[:2] - p[:2]))
            # the lowest the ply can reach at this horizontal distance
            low = p[2] - (np.sqrt(max(hang**2 - max(rho - disc, 0.0) ** 2, 0.0)) if hang else 0.0)
            assert low - v[2] >= carry.CARRY_CLEAR_M - 1e-9, (ply, v, p)
    # both grippers hold from their grips to their own releases, every waypoint in between
    grip_t = {a["ply"]: a for a in doc["actions"] if a["kind"] == "pick"}
    for ply, g in (("P07", "R2.G1"), ("P08", "R2.G2")):
        t0 = next(w.t for w in wps if w.label == "grip" and g in w.contacts)
        t1 = places[ply]["end_s"]
        assert t0 < grip_t[ply]["end_s"]
        assert all(g in w.contacts for w in wps if t0 <= w.t <= t1)


def test_the_second_place_goes_from_the_first_drop_to_its_own_in_the_planned_time(built):
    doc, layout, wps = built["P08"]
    place = next(a for a in doc["actions"] if a.get("from_ply"))
    assert (place["from_ply"], place["ply"]) == ("P08", "P07")
    move = [w for w in wps if 26.0 < w.t <= 36.0]
    assert move[0].label == "leave" and move[-1].label == "release"
    axis = place["axis"]["R2"]
    assert move[0].carriage_m == pytest.approx(axis["from_mm"] / 1000)  # still at P08's drop
    assert move[-1].carriage_m == pytest.approx(axis["to_mm"] / 1000)
    ev = ply_events(layout)["P07"]
    assert next(w.t for w in move if w.label == "drop") == pytest.approx(ev.contact)
    assert next(w.t for w in move if w.label == "over") == pytest.approx(ev.over)
    # the first retreat lifts both pads straight up off the mould (keyed in steps: nothing slides on it)
    release = next(w for w in wps if w.label == "release" and w.t == 26.0)
    retreat = [w for w in move if w.label in ("leave", "retreat")]
    assert [w.label for w in retreat] == ["leave"] * (len(retreat) - 1) + ["retreat"] and len(retreat) > 1
    assert move[len(retreat)].label == "transport"
    for g in release.contacts:
        up = np.array([w.contacts[g][:3, 3] - release.contacts[g][:3, 3] for w in retreat])
        assert np.allclose(up[:, :2], 0) and np.all(np.diff(up[:, 2]) > 0)
        assert up[-1, 2] == pytest.approx(0.35)
    # the descents onto both drops are keyed on straight lines (joints interpolated between two keys arc)
    drops = [i for i, w in enumerate(wps) if w.label == "drop"]
    assert len(drops) == 2
    for i in drops:
        over, steps, drop = wps[i - 4], wps[i - 3 : i], wps[i]
        assert over.label == "over" and [w.label for w in steps] == ["descend"] * 3
        g = next(x for x in drop.contacts if x not in drop.passive)
        a, b = over.contacts[g][:3, 3], drop.contacts[g][:3, 3]
        for w in steps:
            q = w.contacts[g][:3, 3] - a
            assert np.linalg.norm(np.cross(q, b - a)) < 1e-9 and over.t < w.t < drop.t
    # one return after the trip, from the second drop
    ret = [w for w in wps if w.t > 36.0]
    assert [w.label for w in ret] == ["retreat", "tuck", "home"]


@pytest.mark.slow
def test_a_quick_run_that_leaves_out_the_first_drop_places_from_the_table(tmp_path):
    hand_trip(tmp_path / "trip.json", ("P07", "P08"), "P08")
    layout = load_layout(tmp_path / "trip.json", max_plies=1)  # P07 only: its place was from P08's drop
    acts = layout.document.to_json()["actions"]
    assert [(a["kind"], a.get("from_ply")) for a in acts] == [
        ("pick", None),
        ("place", None),
        ("return", None),
    ]
    wps = robot_waypoints(layout)["R2"]
    assert not any(w.passive for w in wps)
    assert [w.label for w in wps if w.t >= 26.0][:3] == ["transport", "clear", "transport"]


@pytest.mark.slow
def test_a_second_pick_with_two_grippers_is_refused_in_one_line(tmp_path):
    doc = hand_trip(tmp_path / "trip.json", ("P07", "P08"), "P07")
    pick = next(a for a in doc["actions"] if a["kind"] == "pick" and a["ply"] == "P08")
    pick["grippers"].append("R2.G3")
    pick["grips"].append({**pick["grips"][0], "gripper": "R2.G3"})
    (tmp_path / "trip.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="two plies per trip are simulated with one gripper each") as e:
        robot_waypoints(load_layout(tmp_path / "trip.json"))
    assert "\n" not in str(e.value) and "P08" in str(e.value)


@pytest.mark.slow
def test_the_gantt_frames_each_trip_with_both_plies(tmp_path):
    doc = hand_trip(tmp_path / "trip.json", ("P07", "P08"), "P08")
    assert trips(doc) == [("R2", "P08", "P07", 0.0, 36.0)]
    doc = {**doc, "approach": "test", "planner": {"engine": "none"}}
    write_gantt(doc, tmp_path / "g.png")
    assert (tmp_path / "g.png").stat().st_size > 1000
    one = {**doc, "actions": [{k: v for k, v in a.items() if k != "from_ply"} for a in doc["actions"]]}
    assert trips(one) == []


@pytest.mark.parametrize("frame_s", [20 / 24, 40 / 24, 80 / 24])
def test_the_straight_steps_never_take_the_frame_of_a_drop_or_release(built, frame_s):
    # the rig keys whole frames: a step rounded onto the release frame would lift the pad off the drop
    doc, layout, _ = built["P08"]
    wps = robot_waypoints(layout, frame_s=frame_s)["R2"]
    frame = {id(w): 1 + round(w.t / frame_s) for w in wps}
    anchors = {frame[id(w)] for w in wps if w.label in ("over", "drop", "release")}
    steps = [w for w in wps if w.label in ("descend", "leave")]
    assert all(frame[id(w)] not in anchors for w in steps)
    assert len({frame[id(w)] for w in steps}) == len(steps)
    # fewer steps as frames get longer: the 4.3 s descents get 2 each at the default, none from 40/24 s
    descents = sum(w.label == "descend" for w in wps)
    assert descents == {20 / 24: 4, 40 / 24: 0, 80 / 24: 0}[frame_s]
