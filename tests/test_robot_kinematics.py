"""core.robot kinematics against the KUKA dimension drawings (hand arithmetic from the offsets)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plyteam.core.robot import kinematics as k
from plyteam.core.robot.catalogue import KR210_R2700_2, KR210_R3100_2, KR240_R2900_2, MODELS

DOWN = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # flange X pointing down


def pose(r, p):
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, p
    return m


@pytest.mark.parametrize(
    "model, wrist, flange",
    [
        # zero pose: arm stretched forward; wrist = (a1 + a2 + d4, 0, d1 + a3), flange d6 further along X
        (KR210_R2700_2, (330 + 1150 + 1220, 0, 645 + 115), (2700 + 215, 0, 760)),
        (KR240_R2900_2, (330 + 1350 + 1220, 0, 645 + 115), (2900 + 240, 0, 760)),
        (KR210_R3100_2, (330 + 1350 + 1420, 0, 645 + 115), (3100 + 240, 0, 760)),
    ],
)
def test_zero_pose_reaches_the_type_names_reach(model, wrist, flange):
    p = k.points(model, np.zeros(6))
    assert np.allclose(p["wrist"], wrist) and np.allclose(p["flange"], flange)
    assert np.allclose(p["R"], np.eye(3))  # flange frame parallel to the base frame at zero
    reach = float(model.name.split(" R")[1][:4])  # the type name's nominal reach: "R2700" = 2700 mm
    assert math.hypot(p["wrist"][0], p["wrist"][1]) == pytest.approx(reach)


def test_kuka_home_pose_has_upper_arm_up_and_flange_down():
    p = k.points(KR210_R2700_2, [0, -90, 90, 0, 90, 0])
    assert np.allclose(p["elbow"], (330, 0, 645 + 1150))
    assert np.allclose(p["wrist"], (330 + 1220, 0, 645 + 1150 + 115))
    assert np.allclose(p["flange"], (1550, 0, 1910 - 215))
    assert np.allclose(p["R"][:, 0], (0, 0, -1))


def test_a1_positive_turns_clockwise_seen_from_above():
    w = k.points(KR210_R2700_2, [90, 0, 0, 0, 0, 0])["wrist"]
    assert np.allclose(w, (0, -2700, 760))


@pytest.mark.parametrize("model", list(MODELS.values()), ids=list(MODELS))
def test_ik_round_trips_fk_over_every_configuration(model):
    rng = np.random.default_rng(7)
    configs = set()
    for _ in range(400):
        q = np.array([rng.uniform(j.min_deg, j.max_deg) for j in model.joints])
        target = k.fk(model, q)
        sols = k.solutions(model, target)
        # the joint vector that made the pose is among them (A4/A6 up to a turn)
        assert any(np.allclose((s.q - q + 180) % 360 - 180, 0, atol=1e-6) for s in sols)
        for s in sols:
            assert np.allclose(k.fk(model, s.q), target, atol=1e-6)
            assert all(j.holds(v, 1e-6) for j, v in zip(model.joints, s.q, strict=True))
            assert k.config_of(model, s.q) == s.config
            configs.add(s.config)
        assert np.allclose(k.solve(model, target, previous=q).q, q, atol=1e-6)  # nearest is itself
    assert len(configs) == 8


def test_a_low_far_pose_needs_a2_below_the_horizontal_and_is_refused():
    # wrist 2200 mm in front of A2 and 700 mm below it: within the links' 2375 mm, but the upper arm would
    # have to point below the horizontal (A2 = atan(700/2200) - 14.0 deg = +3.6 deg > -5 deg)
    wrist = np.array([330 + 2200, 0, 645 - 700])
    with pytest.raises(k.PoseRefused) as e:
        k.solve(KR210_R2700_2, pose(DOWN, wrist + 215 * DOWN[:, 0]))
    assert e.value.joint == "A2" and e.value.limit == -5.0
    assert e.value.value == pytest.approx(3.6, abs=0.2)
    assert "A2" in str(e.value) and "\n" not in str(e.value)


def test_a_wrist_folded_onto_the_shoulder_needs_a3_beyond_its_range():
    # wrist 150 mm in front of A2: the elbow would fold to A3 = atan(115/1220) + 173.7 = 179 deg > 168 deg
    wrist = np.array([330 + 150, 0, 645])
    with pytest.raises(k.PoseRefused) as e:
        k.solve(KR210_R2700_2, pose(np.eye(3), wrist + [215, 0, 0]))
    assert e.value.joint == "A3" and e.value.limit == 168.0
    assert e.value.value == pytest.approx(179.1, abs=0.3)


def test_a_pose_out_of_reach_names_the_distance():
    with pytest.raises(k.PoseRefused) as e:
        k.solve(KR210_R2700_2, pose(np.eye(3), [5215, 0, 760]))
    assert e.value.unit == "mm" and e.value.joint == "A3"
    assert e.value.limit == pytest.approx(1150 + math.hypot(1220, 115))
    assert e.value.value == pytest.approx(math.hypot(5000 - 330, 760 - 645))


def test_a4_beyond_its_range_takes_the_flipped_wrist_or_is_refused():
    m = KR210_R2700_2
    prev = np.array([0, -90, 90, 340, 60, 0])
    target = k.fk(m, [0, -90, 90, 20, 60, 0])  # continuing A4 from 340 to 380: beyond +350
    s = k.solve(m, target, previous=prev)
    assert np.allclose(k.fk(m, s.q), target, atol=1e-6)
    # the flipped wrist: A4 + 180 = 200, A5 = -60, A6 half a turn; never the 320 deg unwinding
    assert s.config.wrist is k.Wrist.FLIP
    assert s.q[3] == pytest.approx(200) and s.q[4] == pytest.approx(-60)
    assert abs(s.q[3] - prev[3]) < 180
    with pytest.raises(k.PoseRefused) as e:
        k.solve(m, target, previous=prev, keep_config=True)
    assert e.value.joint == "A4" and e.value.value == pytest.approx(380) and e.value.limit == 350


def test_a_slow_wrist_turn_is_unwrapped_not_jumped():
    m = KR210_R2700_2
    q = np.array([0, -90, 90, 170, 60, -170])
    for step in range(12):  # A4 and A6 cross +-180 several times: no jump of 360
        nxt = q + [0, 0, 0, 10, 0, -10]
        s = k.solve(m, k.fk(m, nxt), previous=q)
        assert np.allclose(s.q, nxt, atol=1e-6), step
        q = s.q
    assert q[3] == pytest.approx(290) and q[5] == pytest.approx(-290)
