"""The clearance check's distances (worked out by hand) and its conservative advancement (a motion that
tunnels through an obstacle between two samples of the Blender motion check is caught; the minimum it
reports brackets a dense brute-force sampling)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.checks.clearance.advance import advance
from plyteam.core.checks.clearance.geometry import (
    Boxes,
    box_box,
    box_triangle,
    box_triangle_bounds,
    point_triangle,
    segment_segment,
)


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _box(centre, half=(0.5, 0.5, 0.5), rot=None) -> Boxes:
    return Boxes(
        np.array([centre], float), np.array([np.eye(3) if rot is None else rot]), np.array([half], float)
    )


def _d(a: Boxes, b: Boxes) -> float:
    return float(box_box(a, b)[0])


def test_box_distances_by_hand():
    cube = _box((0, 0, 0))
    assert _d(cube, _box((3, 0, 0))) == pytest.approx(2.0)  # face to face
    assert _d(cube, _box((2, 2, 0))) == pytest.approx(math.sqrt(2))  # edge to edge, parallel edges
    # a cube turned 45° about z, 2 m away: its edge (x = 2 - √2/2) against the face x = 0.5
    assert _d(cube, _box((2, 0, 0), rot=_rz(math.pi / 4))) == pytest.approx(1.5 - math.sqrt(2) / 2)
    # crossed edges: one cube turned about z (edge along z at x = √2/2), the other about y (edge along y
    # at x = 2 - √2/2): the closest points are the edges' midpoints, 2 - √2 apart
    a = _box((0, 0, 0), rot=_rz(math.pi / 4))
    b = _box((2, 0, 0), rot=_ry(math.pi / 4))
    assert _d(a, b) == pytest.approx(2 - math.sqrt(2))
    # two bars crossing like a plus sign, one thinner: no corner of either lies inside the other
    bar_x = _box((0, 0, 0), (2.0, 0.1, 0.05))
    bar_y = _box((0, 0, 0), (0.1, 2.0, 0.2))
    assert _d(bar_x, bar_y) == 0.0
    # a scaled frame (the bar's keyed length): a box 0..1 scaled 3× along x reaches x = 3
    scaled = Boxes.of(np.array([[0, -0.5, -0.5]]), np.array([[1, 0.5, 0.5]]), np.diag([3.0, 1, 1, 1])[None])
    assert _d(scaled, _box((4.5, 0, 0))) == pytest.approx(1.0)


def test_segment_and_triangle_distances_by_hand():
    p = lambda *v: np.array([v], float)  # noqa: E731
    # skew segments: x axis and a segment along y at height 1 over x = 0.5
    assert segment_segment(p(0, 0, 0), p(1, 0, 0), p(0.5, -1, 1), p(0.5, 1, 1))[0] == pytest.approx(1.0)
    # parallel segments offset by 0.3, overlapping in x
    assert segment_segment(p(0, 0, 0), p(1, 0, 0), p(0.5, 0.3, 0), p(2, 0.3, 0))[0] == pytest.approx(0.3)
    # collinear, a gap of 0.5 between their ends
    assert segment_segment(p(0, 0, 0), p(1, 0, 0), p(1.5, 0, 0), p(2, 0, 0))[0] == pytest.approx(0.5)
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    pts = np.array([[[0.2, 0.2, 0.7], [2, 0, 0], [-1, -1, 0], [0.5, 0.5, 1]]], float)
    got = point_triangle(pts, tri)[0]
    # above the face; beyond the vertex (1, 0, 0); beyond the origin; over the hypotenuse's midpoint
    assert got == pytest.approx([0.7, 1.0, math.sqrt(2), 1.0])
    cube = _box((0, 0, 0))
    assert box_triangle(cube, tri + [0, 0, 2])[0] == pytest.approx(1.5)  # a triangle flat 2 m up
    assert box_triangle(cube, tri - [0.2, 0.2, 0])[0] == 0.0  # cutting through the cube
    # a triangle standing beside the cube, its vertex 0.25 beyond the face x = 0.5
    side = np.array([[[0.75, 0, 0], [2, -1, 0], [2, 1, 0]]], float)
    assert box_triangle(cube, side)[0] == pytest.approx(0.25)


def test_box_distance_is_the_least_over_dense_surface_samples():
    rng = np.random.default_rng(3)

    def surface(b: Boxes, n: int = 16) -> np.ndarray:
        u = np.linspace(-1, 1, n)
        g = np.array(np.meshgrid(u, u)).reshape(2, -1).T
        faces = []
        for k in range(3):
            for s in (-1, 1):
                f = np.insert(g, k, s, axis=1)
                faces.append(f)
        local = np.vstack(faces) * b.half[0]
        return local @ b.axes[0].T + b.centre[0]

    for _ in range(6):

        def rnd() -> Boxes:
            q, _r = np.linalg.qr(rng.normal(size=(3, 3)))
            return _box(rng.uniform(-1, 1, 3), rng.uniform(0.1, 0.6, 3), q)

        a, b = rnd(), rnd()
        a = Boxes(a.centre + [1.8, 0, 0], a.axes, a.half)  # mostly apart, some touching
        exact = _d(a, b)
        pa, pb = surface(a), surface(b)
        brute = min(
            np.linalg.norm(pa[k : k + 200, None] - pb[None], axis=2).min() for k in range(0, len(pa), 200)
        )
        spacing = 2 * float(max(a.half.max(), b.half.max())) / 15
        assert exact <= brute + 1e-9
        if exact > 0:
            assert brute <= exact + 2 * spacing


def test_the_cheap_box_triangle_bounds_bracket_the_exact_distance():
    """The bounds that let the tool's check skip triangles are bounds: lower <= exact <= upper on random
    boxes and triangles (apart, touching, cutting, slivers), and the lower one is exact for a box over a
    triangle's interior, where ties between the triangles of a flat tool cost the most."""
    rng = np.random.default_rng(11)
    n = 4000
    q, _r = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    boxes = Boxes(rng.uniform(-1, 1, (n, 3)), q, rng.uniform(0.01, 0.6, (n, 3)))
    tri = rng.uniform(-1.5, 1.5, (n, 3, 3)) * rng.uniform(0.05, 1, (n, 1, 1))
    tri[: n // 10, 2] = tri[: n // 10, 1] + 1e-7  # slivers
    low, high = box_triangle_bounds(boxes, tri)
    exact = box_triangle(boxes, tri)
    assert (low <= exact + 1e-12).all() and (exact <= high + 1e-12).all()
    assert (exact == 0).sum() > n // 10 and (exact > 0.3).sum() > n // 10
    flat = np.array([[[-2.0, -2, 0], [2, -2, 0], [0, 2, 0]]])
    cube = _box((0.1, -0.3, 0.75), (0.25, 0.25, 0.25), _rz(0.4))
    assert box_triangle_bounds(cube, flat)[0][0] == pytest.approx(0.5) == box_triangle(cube, flat)[0]


def _moving_box(speed: float, start: float):
    """A 0.1 m cube flying along x at ``speed`` from x = ``start``, and a 0.1 m wall at the origin."""
    wall = _box((0, 0, 0), (0.05, 0.5, 0.5))

    def distance(t: float):
        d = _d(_box((start + speed * t, 0, 0), (0.05, 0.05, 0.05)), wall)
        return d, ("cube", "wall"), ("cube/wall",) if d <= 0 else ()

    return distance


def test_a_motion_tunnelling_between_two_samples_of_the_blender_check_is_caught():
    # at 5 m/s the cube touches the wall while its centre is within 0.1 m of it: 0.04 s. The Blender motion
    # check samples every 20/24/4 = 0.2083 s and, from x = -0.6 m, sees it at -0.6 and +0.4417 m: 0.5 m
    # before the wall, then 0.3417 m past it — never touching
    distance = _moving_box(5.0, -0.6)
    step = 20 / 24 / 4
    sampled = [distance(k * step)[0] for k in range(6)]
    assert min(sampled) == pytest.approx(0.3417, abs=1e-3)
    res = advance(distance, lambda t: 5.0, np.array([]), 0.0, 1.0)
    assert res.contacts, "the continuous check missed the wall"
    t0, t1, parts = res.contacts[0]
    # touching from x = -0.1 (t = 0.1 s) to x = +0.1 (t = 0.14 s), within one contact step
    assert t0 == pytest.approx(0.1, abs=0.021) and t1 == pytest.approx(0.14, abs=0.021)
    assert parts == ["cube/wall"]


def test_a_speed_bound_too_low_is_what_soundness_rests_on():
    # the same motion with the bound claimed 20× too low: the steps jump over the wall
    res = advance(_moving_box(5.0, -0.6), lambda t: 0.1, np.array([]), 0.0, 1.0)
    assert not res.contacts


@pytest.mark.slow
def test_minimum_clearance_brackets_a_dense_sampling():
    # a cube passing the wall's edge 0.137 m beside it: clearance 0.137 m at its closest
    wall = _box((0, 0, 0), (0.05, 0.5, 0.5))

    def distance(t: float):
        d = _d(_box((-1 + 2 * t, 0.687, 0.2), (0.05, 0.05, 0.05)), wall)
        return d, ("cube", "wall"), ()

    res = advance(distance, lambda t: 2.0, np.array([]), 0.0, 1.0)
    dense = min(distance(t)[0] for t in np.linspace(0, 1, 4001))
    assert dense == pytest.approx(0.137, abs=1e-6)
    assert not res.contacts
    assert dense - 1e-3 <= res.minimum.d <= dense + 1e-3
    assert res.lower_bound <= dense + 1e-9 and res.lower_bound >= dense - 1e-3


def test_per_pair_envelope_steps_by_the_pair_that_limits_it():
    from plyteam.core.checks.clearance.advance import Envelope, Sample, interval_lower

    # pair 1: 1 m apart closing at most at 0.1 m/s; pair 2: 10 m apart at 10 m/s. One global bound
    # (10.1 m/s from the least distance 1 m) steps 1 / 10.1 = 0.099 s; per pair the step is
    # min(1 / 0.1, 10 / 10) = 1 s, and the envelope at 1 s is min(1 - 0.1, 10 - 10) = 0
    ahead, behind = Envelope.of(np.array([1.0, 10.0]), np.array([0.1, 10.0]), 0.0)
    assert ahead.reach(0.0) == pytest.approx(1.0)
    assert ahead.at(1.0) == pytest.approx(0.0)
    assert ahead.reach(0.5) == pytest.approx(0.95)  # (10 - 0.5) / 10
    # two samples 1 s apart at 1 m, closing / opening at most at 1 m/s: the cones cross at 0.5 s, 0.5 m
    a = Sample(0.0, 1.0, ("a", "b"), *Envelope.of(np.array([1.0]), np.array([1.0]), 0.0))
    b = Sample(1.0, 1.0, ("a", "b"), *Envelope.of(np.array([1.0]), np.array([1.0]), 0.0))
    assert interval_lower(a, b) == pytest.approx(0.5)
    # the compact form (KEEP pairs and one line under the rest) never exceeds the full envelope
    rng = np.random.default_rng(5)
    d, v = rng.uniform(0.1, 3, 500), rng.uniform(0, 4, 500)
    env, _ = Envelope.of(d, v, 0.0)
    for tau in (0.0, 0.05, 0.3, 1.0):
        assert env.at(tau) <= float((d - v * tau).min()) + 1e-12
    assert env.reach(0.0) <= float((d / np.where(v > 0, v, 1e-300)).min()) + 1e-12


def test_a_tunnelling_cube_is_caught_with_a_fast_far_pair_beside_it():
    from plyteam.core.checks.clearance.advance import Envelope, advance_pairs

    # the tunnelling cube of the test above, and a second pair 5 m apart moving at 50 m/s away: per pair
    # the step is set by the cube, and the contact is still found between 0.1 and 0.14 s
    cube = _moving_box(5.0, -0.6)

    def probe(t: float):
        d, parts, touching = cube(t)
        dist, v = np.array([d, 5.0 + 50 * t]), np.array([5.0, 50.0])
        ahead, behind = Envelope.of(dist, v, 0.0)
        return min(d, dist[1]), parts, touching, ahead, behind

    res = advance_pairs(probe, np.array([]), 0.0, 1.0)
    assert res.contacts
    t0, t1, _parts = res.contacts[0]
    assert t0 == pytest.approx(0.1, abs=0.021) and t1 == pytest.approx(0.14, abs=0.021)


class _Flying:
    """A 0.1 m cube flying along x at ``speed`` from x = ``start``, claiming the speed bound ``bound``."""

    labels = ("cube",)
    keys = np.zeros(0)

    def __init__(self, speed: float, start: float, bound: float):
        self.speed, self.start, self.bound = speed, start, bound

    def poses(self, t):
        from plyteam.core.checks.clearance.bodies import Poses

        n = len(t)
        centre = np.zeros((n, 1, 3))
        centre[:, 0, 0] = self.start + self.speed * np.asarray(t)
        return Poses(centre, np.broadcast_to(np.eye(3), (n, 1, 3, 3)).copy(), np.full((n, 1, 3), 0.05))

    def speeds(self, a):
        return np.full((len(a), 1), self.bound)


def _wall():
    from plyteam.core.checks.clearance.bodies import Poses
    from plyteam.core.checks.clearance.sweep import Fixed

    return Fixed(Poses(np.zeros((1, 1, 3)), np.eye(3)[None, None], np.array([[[0.05, 0.5, 0.5]]])), ("wall",))


def test_the_batched_sweep_catches_the_tunnel_and_a_bound_20x_too_low_misses_it():
    from plyteam.core.checks.clearance.sweep import sweep

    # the tunnelling cube above (5 m/s from x = -0.6 m): touching the wall from 0.1 to 0.14 s
    res = sweep(_Flying(5.0, -0.6, 5.0), _wall(), 0.0, 1.0)
    assert res.contacts, "the batched check missed the wall"
    t0, t1, parts = res.contacts[0]
    assert t0 == pytest.approx(0.1, abs=0.021) and t1 == pytest.approx(0.14, abs=0.021)
    assert parts == ["cube/wall"]
    assert res.min_d == 0.0
    # the bound claimed 20x too low: the intervals are "proven" over the wall
    low = sweep(_Flying(5.0, -0.6, 0.25), _wall(), 0.0, 1.0)
    assert not low.contacts


def _passing() -> _Flying:
    # the cube 0.1 m wide flying at 2 m/s along x, 0.687 m beside the wall's centre plane in y: its face
    # at y = 0.637, the wall's at 0.5, so 0.137 m at its closest (worked out by hand), while it is over it
    side = _Flying(2.0, -1.0, 2.0)
    poses = side.poses

    def shifted(t):
        p = poses(t)
        p.centre[:, 0, 1] = 0.687
        return p

    side.poses = shifted
    return side


def test_the_batched_sweep_brackets_a_pass_at_a_known_distance():
    from plyteam.core.checks.clearance.sweep import sweep

    res = sweep(_passing(), _wall(), 0.0, 1.0)
    assert not res.contacts
    assert res.min_d == pytest.approx(0.137, abs=1e-3)
    assert 0.137 - 1e-3 - 1e-9 <= res.lower_bound <= 0.137 + 1e-9


def test_a_long_motion_bracketed_chunk_by_chunk_keeps_the_same_bracket(monkeypatch):
    """Past the kept arrays' budget the sweep brackets what it holds against the least clearance so far
    (which later chunks may still lower): the bracket of the pass stays the hand-worked 0.137 m."""
    from plyteam.core.checks.clearance import sweep as sweep_module

    side = _passing()
    monkeypatch.setattr(sweep_module, "FIRST_STEP_S", 0.02)
    monkeypatch.setattr(sweep_module, "CHUNK", 3)
    monkeypatch.setattr(sweep_module, "KEPT_BYTES", 1)
    res = sweep_module.sweep(side, _wall(), 0.0, 1.0)
    assert not res.contacts
    assert res.min_d == pytest.approx(0.137, abs=1e-3)
    assert 0.137 - 1e-3 - 1e-9 <= res.lower_bound <= 0.137 + 1e-9


def test_the_robots_boxes_at_many_instants_equal_the_one_instant_frames():
    from plyteam.core.checks.clearance.bodies import RobotBodies, frames_at
    from plyteam.core.motion.layout import load_layout
    from plyteam.core.motion.trajectory import trajectories

    plan = Path(__file__).resolve().parent / "data" / "kr210_cell" / "table_handshake.plan.json"
    layout = load_layout(plan, cloth=False)
    for traj in trajectories(layout, 24, 20).values():
        bodies = RobotBodies.of(traj)
        t = np.append(np.random.default_rng(2).uniform(-1, traj.times[-1] + 1, 40), traj.times[:5])
        one = np.array([bodies._plan.frames(traj, x) for x in t])
        assert np.abs(frames_at(bodies, t) - one).max() < 1e-9


def test_a_pass_closer_than_the_safety_distance_is_reported_where_it_is_closer():
    from plyteam.core.checks.clearance.sweep import sweep

    # the pass above (0.137 m at its closest) against a safety distance of 0.2 m: the gap is
    # sqrt(dx² + 0.137²) with dx = |x| - 0.1 (the two half widths), below 0.2 m while |x| < 0.1 +
    # sqrt(0.2² - 0.137²) = 0.2457 m, x = -1 + 2t: from t = 0.3771 s to 0.6229 s (by hand)
    side = _Flying(2.0, -1.0, 2.0)
    poses = side.poses

    def shifted(t):
        p = poses(t)
        p.centre[:, 0, 1] = 0.687
        return p

    side.poses = shifted
    res = sweep(side, _wall(), 0.0, 1.0, threshold=0.2)
    assert len(res.contacts) == 1
    t0, t1, parts = res.contacts[0]
    assert t0 == pytest.approx(0.3771, abs=0.021) and t1 == pytest.approx(0.6229, abs=0.021)
    assert parts == ["cube/wall"]
    # farther than the safety distance everywhere: nothing
    assert not sweep(side, _wall(), 0.0, 1.0, threshold=0.13).contacts


def test_the_safety_distance_holds_where_the_workspace_model_applies_it():
    from plyteam.core.checks.clearance.check import safety_windows
    from plyteam.core.model.plan import Plan, PlanAction, Planner

    def act(kind, ply, robots, t0, t1, option=0):
        return PlanAction(kind, ply, tuple(robots), (), t0, t1, option)

    actions = (
        # a team ply: both robots carry it, then return on their own: no safety distance between them
        act("pick", "P1", ["R1", "R2"], 0, 5),
        act("place", "P1", ["R1", "R2"], 5, 20),
        act("return", "P1", ["R1"], 20, 26),
        act("return", "P1", ["R2"], 20, 28),
        # R1 alone on P2 (30-60 s), R2 alone on P3 (50-80 s): both at work from 50 to 60 s
        act("pick", "P2", ["R1"], 30, 35),
        act("place", "P2", ["R1"], 35, 52),
        act("return", "P2", ["R1"], 52, 60),
        act("pick", "P3", ["R2"], 50, 55),
        act("place", "P3", ["R2"], 55, 70),
        act("return", "P3", ["R2"], 70, 80),
    )
    plan = Plan("plyteam.plan/2", "optimal", 80.0, ("R1", "R2"), ("P1", "P2", "P3"), (), actions, Planner())
    assert safety_windows(plan, "R1", "R2") == [(50.0, 60.0)]
