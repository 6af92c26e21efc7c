"""The batched IK of the rig keys (``core.robot.kinematics.raw_many``, ``core.motion.kinematics.ik_run``)
against the scalar IK it replaces, kept as the reference, and against forward kinematics. The batch
equals the scalar IK to rounding (:data:`ULPS`): bitwise where numpy's array sin/cos/atan2 are libm's
(AVX2), a few ulps off where numpy uses its AVX-512 SIMD kernels for arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plyteam.core.motion import kinematics as mk
from plyteam.core.robot import kinematics as k
from plyteam.core.robot.catalogue import KR210_R2700_2

M = KR210_R2700_2
#: joints in degrees or radians: what a few ulps of the trigonometric functions leave in the answer
ULPS = 1e-9
#: A5 this close to 0 (degrees): A4 and A6 are within rounding of a singular wrist, and which of them
#: takes the wrist's turn depends on the last ulp of the trigonometry
NEAR_SINGULAR_DEG = 1e-3
LO = np.array([j.min_deg for j in M.joints])
HI = np.array([j.max_deg for j in M.joints])


def _random_poses(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Flange poses (mm) of joints drawn 30 % beyond every range, and wrist centres anywhere in a 9 m
    cube (most out of reach); plus the two singular kinds (A5 = 0, the wrist centre on A1)."""
    span = HI - LO
    q = rng.uniform(LO - 0.3 * span, HI + 0.3 * span, size=(n, 6))
    q[: n // 10, 4] = 0.0  # A5 = 0: only A4 + A6 fixed
    poses = [k.fk(M, v) for v in q]
    for _ in range(n // 4):
        m = k.fk(M, rng.uniform(LO, HI))
        m[:3, 3] = rng.uniform(-4500, 4500, 3)
        poses.append(m)
    g = M.geometry  # then a flange pointing +X from a wrist centre on the A1 axis
    poses.append(np.array([[1.0, 0, 0, g.d6], [0, 1.0, 0, 0], [0, 0, 1.0, g.d1 + 1000.0], [0, 0, 0, 1]]))
    return q, np.array(poses)


def _same_angles(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal joints (degrees) to rounding, a turn apart counting as equal: a joint at exactly ±180°
    (a candidate before any range or nearest-turn choice) lands on either side by an ulp."""
    return bool(np.all(np.abs((np.asarray(a) - b + 180.0) % 360.0 - 180.0) <= ULPS))


def test_raw_many_lists_every_candidate_of_the_scalar_ik_to_rounding():
    rng = np.random.default_rng(7)
    _, poses = _random_poses(rng, 600)
    raw = k.raw_many(M, poses)
    # the pose on A1, and A5 = 0 poses (those whose A5 rounds to below 1e-9 rad) go to the scalar path
    assert (
        raw.hinted[-1]
        and raw.hinted[: len(poses) // 10].any()
        and not raw.hinted[len(poses) // 10 : -1].any()
    )
    assert raw.out_of_reach.any() and not raw.out_of_reach.all()
    near = 0
    for i, pose in enumerate(poses):
        hints = (float(rng.uniform(-180, 180)), float(rng.uniform(-180, 180)))
        ref, got = k._raw(M, pose, *hints), raw.items(M, i, *hints)
        assert len(ref) == len(got)
        for a, b in zip(ref, got, strict=True):
            if isinstance(a, k._Miss):
                assert a == b
            else:
                assert a[0] == b[0]
                if abs(a[1][4]) < NEAR_SINGULAR_DEG:  # A4 and A6 split by rounding: both reach the pose
                    near += 1
                    for q in (a[1], b[1]):
                        assert np.allclose(k.fk(M, q), pose, rtol=0, atol=1e-6), (i, q)
                else:
                    assert _same_angles(a[1], b[1]), i
    assert 0 < near < len(poses)  # the A5 = 0 poses solved both ways, the rest joint for joint


def test_configs_of_is_config_of():
    q, _ = _random_poses(np.random.default_rng(3), 400)
    assert k.configs_of(M, q) == [k.config_of(M, v) for v in q]


def test_a_refusal_names_the_joint_as_solve_does():
    pose = k.fk(M, [0.0, -150.0, 90.0, 0.0, 45.0, 0.0])  # A2 beyond its -140 deg in every configuration
    raw = k.raw_many(M, pose[None])
    prev = np.array([0.0, -90.0, 90.0, 0.0, 45.0, 0.0])
    items = raw.items(M, 0, 0.0, 0.0)
    assert k.select(M, items, prev, k.config_of(M, prev)) is None
    with pytest.raises(k.PoseRefused) as e:
        k.solve(M, pose, prev, keep_config=True)
    got = k.refusal(M, pose, items, prev, k.config_of(M, prev))
    assert e.value.joint == got.joint == "A2" and str(got) == str(e.value)
    assert got.limit == -140.0 and got.value < -140.0  # the configuration that misses by least


def _path(rng: np.random.Generator, n: int, step_deg: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A random walk of joint vectors (KUKA deg), bouncing off ``lo``..``hi``."""
    q = [rng.uniform(0.75 * lo + 0.25 * hi, 0.25 * lo + 0.75 * hi)]
    for _ in range(n - 1):
        nxt = q[-1] + rng.normal(0.0, step_deg, 6)
        q.append(np.where((nxt < lo) | (nxt > hi), q[-1] - (nxt - q[-1]), nxt))
    return np.array(q)


def _metres(m: np.ndarray) -> np.ndarray:
    out = np.array(m, float)
    out[:3, 3] /= 1000.0
    return out


def test_model_run_is_the_scalar_ik_key_after_key_and_reaches_each_pose():
    rng = np.random.default_rng(11)
    geom = mk.ArmGeometry.of_model(M)
    span = HI - LO
    walk = _path(rng, 500, 4.0, LO - 0.15 * span, HI + 0.15 * span)  # runs beyond the ranges too
    poses = np.array([_metres(k.fk(M, v)) for v in walk])
    holds = rng.random(len(poses)) < 0.5
    prev0 = np.array([0.0, 0.3, 0.0, 0.0, 1.2, 0.0])
    got = mk.ik_run(geom, poses, prev0, holds)
    prev, refused = prev0, 0
    for i, pose in enumerate(poses):
        q, _err, why = mk.ik_model(geom, pose, prev, bool(holds[i]), error=False)
        assert np.allclose(got[i], q, rtol=0, atol=ULPS), i
        if why is None and not np.array_equal(q, prev):
            # an independent check of the answer: the real arm's FK puts the flange on the pose
            reach = k.fk(M, mk.kuka_of_rig(q))
            assert np.max(np.abs(reach[:3, 3] - 1000.0 * pose[:3, 3])) < 1e-6  # mm: 1e-9 m
            assert np.max(np.abs(reach[:3, :3] - pose[:3, :3])) < 1e-9
            assert np.all(mk.kuka_of_rig(q) >= LO - 1e-6) and np.all(mk.kuka_of_rig(q) <= HI + 1e-6)
        refused += why is not None or (holds[i] and np.array_equal(q, prev))
        prev = q
    assert refused > 0  # the walk leaves the ranges: some keys keep the previous joints


def test_the_chosen_configuration_is_the_nearest_in_the_previous_ones():
    """Brute force: every solution of the previous key's configuration, every turn of A1/A4/A6 within
    its range; the chosen joints need the least travel time of them all."""
    rng = np.random.default_rng(5)
    walk = _path(rng, 80, 6.0, LO + 0.05 * (HI - LO), HI - 0.05 * (HI - LO))
    prev, checked = walk[0], 0
    for v in walk[1:]:
        pose = k.fk(M, v)
        want = k.config_of(M, prev)
        if k.config_of(M, v) != want:  # the walk crossed into another configuration
            prev = v
            continue
        checked += 1
        raw = k.raw_many(M, pose[None])
        chosen = k.select(M, raw.items(M, 0, float(prev[0]), float(prev[3])), prev, want)
        assert chosen is not None and chosen.config == want
        cands = []
        for s in k.solutions(M, pose):
            if s.config != want:
                continue
            for turns in np.ndindex(3, 3, 3):
                c = s.q.copy()
                c[[0, 3, 5]] += 360.0 * (np.array(turns) - 1)
                if (
                    np.all(c >= LO - 1e-6)
                    and np.all(c <= HI + 1e-6)
                    and np.all(np.abs(c - prev)[[3, 5]] <= 180)
                ):
                    cands.append(c)
        best = min(k.travel_s(M, prev, c) for c in cands)
        assert k.travel_s(M, prev, chosen.q) == pytest.approx(best, abs=1e-12)
        np.testing.assert_allclose(k.fk(M, chosen.q), pose, atol=1e-9)
        prev = chosen.q
    assert checked >= 40


def test_free_run_is_the_unlimited_ik_key_after_key():
    rng = np.random.default_rng(2)
    geom = mk.ArmGeometry.for_reach(2.6)
    walk = np.radians(_path(rng, 600, 5.0, np.full(6, -400.0), np.full(6, 400.0)))
    walk[::37, 4] = 0.0  # A5 = 0
    poses = mk.fk_many(geom, walk)
    got = mk.ik_run(geom, poses, np.zeros(6), np.zeros(len(poses), bool))
    prev, turned = np.zeros(6), 0
    for i, pose in enumerate(poses):
        q, _ = mk.ik(geom, pose, prev, error=False)
        assert np.allclose(got[i], q, rtol=0, atol=ULPS), i
        turned += abs(q[0]) > math.pi
        np.testing.assert_allclose(mk.fk(geom, q)[:3, 3], pose[:3, 3], atol=1e-9)
        prev = q
    assert turned > 0  # A1 unwrapped beyond half a turn: the keys the batch hands back to ik


def test_float_limits_and_turns_equal_the_array_definitions():
    """``_limited_floats`` and ``_nearest_turn_float`` (the per-key choice, with their shortcuts for a
    value already in [-180, 180) or a turn well within 180 of the reference) against ``_limited`` and
    ``_nearest_turn``, the definitions, at random values and at the ties (±180, ±540, half a turn off)."""
    rng = np.random.default_rng(21)
    bounds = k._bounds(M)
    cfg = k._CONFIGS[0]
    edges = [-900.0, -540.0, -360.0, -180.0, 0.0, 180.0, 360.0, 540.0, 900.0, 185.0, -185.0, 350.0, -350.0]
    near = [*np.nextafter(edges, -np.inf), *np.nextafter(edges, np.inf)]
    values = np.concatenate([rng.uniform(-1000.0, 1000.0, 3000), edges, near])
    for v in values.tolist():
        for ref in [*rng.uniform(-400.0, 400.0, 3).tolist(), v + 180.0, v - 180.0, v + 179.0, v - 540.0]:
            for j in range(6):
                assert k._nearest_turn_float(bounds[j], v, ref) == k._nearest_turn(M, j, v, ref), (j, v, ref)
    every_joint_at_an_edge = [np.array([v, -90.0, 90.0, v, 45.0, v]) for v in [*edges, *near]]
    for q in [*every_joint_at_an_edge, *(rng.choice(values, 6) for _ in range(3000))]:
        want, got = k._limited(M, cfg, q), k._limited_floats(M, bounds, cfg, q.tolist())
        if isinstance(want, k._Miss):
            assert isinstance(got, k._Miss) and (got.joint, got.value, got.limit) == (
                want.joint,
                want.value,
                want.limit,
            )
        else:
            assert [v.tolist() for v in want] == got, q


def test_candidates_choose_as_all_items():
    """``RawMany.candidates`` (the previous configuration's joints only) gives :func:`select` the same
    choice as every item, for each of the eight configurations wanted, singular poses and ones out of
    reach included."""
    rng = np.random.default_rng(23)
    _, poses = _random_poses(rng, 400)
    prevs = rng.uniform(LO, HI, size=(len(poses), 6))
    raw = k.raw_many(M, poses)
    found = empty = 0
    for i, prev in enumerate(prevs):
        hints = float(prev[0]), float(prev[3])
        for want in k._CONFIGS:
            a = k.select(M, raw.items(M, i, *hints), prev, want)
            b = k.select(M, raw.candidates(M, i, *hints, want), prev, want)
            assert (a is None) == (b is None), (i, want)
            if a is not None:
                assert a.config == b.config and np.allclose(a.q, b.q, rtol=0, atol=ULPS)
                found += 1
            else:
                empty += 1
    assert found > 100 and empty > 100
