"""Mid-motion the rig's IK keeps the arm's configuration (issue 20 item 2): a pose the KR 210 reaches
only over the top (shoulder back) is not keyed as a flip from the front configuration; the joints stay
and the error says how far off the flange is."""

from __future__ import annotations

import numpy as np
from plyteam.core.motion.kinematics import ArmGeometry, fk, ik_model, rig_of_kuka
from plyteam.core.robot.catalogue import model_named
from plyteam.core.robot.kinematics import Shoulder, config_of

KR210 = model_named("KR 210 R2700-2", "test")
# R2's flipped key in tests/data/kr210_cell before the lane was narrowed (docs/robots.md): over the top
BACK = np.array([171.2, -80.6, -108.6, -174.0, 49.7, 78.6])
FRONT = np.array([-8.7, -139.2, 141.1, 5.3, 57.4, 79.7])  # the key before it, front/up/noflip


def test_a_pose_only_the_back_configuration_reaches_is_not_keyed_mid_motion():
    geom = ArmGeometry.of_model(KR210)
    assert config_of(KR210, BACK).shoulder is Shoulder.BACK
    assert config_of(KR210, FRONT).shoulder is Shoulder.FRONT
    pose = fk(geom, rig_of_kuka(BACK))
    prev = rig_of_kuka(FRONT)
    # free to change (at a stop): the back configuration, which puts the flange there
    q, err, refused = ik_model(geom, pose, prev)
    assert refused is None and err < 1e-9
    assert np.degrees(np.abs(q - prev)).max() > 180.0
    # mid-motion: refused, naming a joint, the joints kept, the flange's miss measured (m)
    q, err, refused = ik_model(geom, pose, prev, hold=True)
    assert refused is not None and refused.joint in ("A1", "A2", "A3", "A4", "A5", "A6")
    assert np.array_equal(q, prev)
    miss = float(np.linalg.norm(fk(geom, prev)[:3, 3] - pose[:3, 3]))
    assert err == miss and miss > 0.01
