"""``select`` on Python floats against the numpy-array form it replaced (kept here as the reference), to
the bit; and the motion's cheap ``norm`` / cached slot inverse against numpy's own."""

from __future__ import annotations

import numpy as np
from plyteam.core.geometry import vectors
from plyteam.core.motion import layout, rig
from plyteam.core.robot import kinematics as k
from plyteam.core.robot.catalogue import KR210_R2700_2
from plyteam.core.robot.model import JOINTS

M = KR210_R2700_2


def _reference_select(model, items, prev, want, misses):
    """The numpy-array ``select`` before the float rewrite (``_limited``, ``_nearest_turn``, ``travel_s``)."""
    best = None
    for item in items:
        if isinstance(item, k._Miss):
            if want is None or item.config in (want, k.Config(want.shoulder, want.elbow, k.Wrist.NOFLIP)):
                misses.append(item)
            continue
        config, q = item
        if want is not None and config != want:
            continue
        lim = k._limited(model, config, q)
        if isinstance(lim, k._Miss):
            misses.append(lim)
            continue
        for cand in lim:
            v = cand.copy()
            for j in (0, 3, 5):
                t = k._nearest_turn(model, j, float(v[j]), float(prev[j]))
                if t is not None:
                    v[j] = t
            if want is not None:
                long_way = [j for j in (3, 5) if abs(v[j] - prev[j]) > 180.0 + k._TOL_DEG]
                if long_way:
                    j = long_way[0]
                    other = float(v[j]) + (360.0 if v[j] < prev[j] else -360.0)
                    misses.append(k._Miss(config, JOINTS[j], other, k._limit_towards(model, j, other), "deg"))
                    continue
            cost = (k.travel_s(model, prev, v), float(np.sum((v - prev) ** 2)))
            if best is None or cost < best[:2]:
                best = (*cost, k.Solution(v, config))
    return None if best is None else best[2]


def _miss_key(m):
    return (m.config, m.joint, m.value, m.limit, m.unit)


def test_select_equals_the_numpy_array_form_to_the_bit():
    rng = np.random.default_rng(7)
    lo = np.array([j.min_deg for j in M.joints])
    hi = np.array([j.max_deg for j in M.joints])
    chosen = refused = 0
    for _ in range(1500):
        q_true = rng.uniform(lo, hi)
        pose = k.fk(M, q_true)
        # previous joints near the pose's (A4/A6 up to a turn away) or anywhere in the ranges
        prev = q_true + rng.normal(0, 20, 6) if rng.random() < 0.7 else rng.uniform(lo, hi)
        prev[[3, 5]] += rng.choice([-360.0, 0.0, 360.0], 2)
        items = k._raw(M, pose, float(prev[0]), float(prev[3]))
        for want in (None, k.config_of(M, prev)):
            m_new, m_ref = [], []
            got = k.select(M, items, prev, want, m_new)
            ref = _reference_select(M, items, prev, want, m_ref)
            assert (got is None) == (ref is None)
            if ref is not None:
                chosen += 1
                assert got.config == ref.config
                assert got.q.dtype == ref.q.dtype and np.array_equal(got.q, ref.q)
                assert got.q.tobytes() == ref.q.tobytes()
            else:
                refused += 1
            assert [_miss_key(m) for m in m_new] == [_miss_key(m) for m in m_ref]
    # both branches exercised: a test that only ever chose (or only refused) would prove less
    assert chosen > 1000 and refused > 20


def test_norm_and_eye4_are_numpys_to_the_bit():
    rng = np.random.default_rng(3)
    for _ in range(20000):
        v = rng.normal(size=int(rng.integers(3, 5))) * 10 ** rng.uniform(-4, 4)
        assert vectors.norm(v) == float(np.linalg.norm(v))
    e = layout.eye4()
    e[0, 1] = 5.0  # a fresh copy each time
    assert np.array_equal(layout.eye4(), np.eye(4))


def test_cached_slot_inverse_is_the_inverse_of_a_fresh_slot():
    for count in (1, 2, 3, 4):
        for i in range(count):
            for turned in (False, True):
                slot = rig.slot_matrix(i, count) @ rig._TURN if turned else rig.slot_matrix(i, count)
                assert np.array_equal(rig._flange_of_slot(i, count, turned), np.linalg.inv(slot))
            m = rig.slot_matrix(i, count, raised=True)
            m[0, 3] += 1.0  # the caller's copy, not the cache
            assert rig.slot_matrix(i, count, raised=True)[0, 3] == m[0, 3] - 1.0
