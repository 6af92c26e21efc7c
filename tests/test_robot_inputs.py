"""Robot models entering plyteam: bad data -> one line; a URDF of a real robot -> the built-in arm."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.cli.main import main
from plyteam.core.inputs.cell import load_cell
from plyteam.core.robot import kinematics as k
from plyteam.core.robot.catalogue import KR210_R2700_2
from plyteam.core.robot.model import checked

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "tests" / "data" / "robots" / "kr210_r2700_2.urdf"
JOINTS = [f"joint_{i}" for i in range(1, 7)]


def _bad_geometry(**kw):
    return dataclasses.replace(KR210_R2700_2, geometry=dataclasses.replace(KR210_R2700_2.geometry, **kw))


def _bad_joint(i, **kw):
    joints = list(KR210_R2700_2.joints)
    joints[i] = dataclasses.replace(joints[i], **kw)
    return dataclasses.replace(KR210_R2700_2, joints=tuple(joints))


@pytest.mark.parametrize(
    "model, message",
    [
        (_bad_geometry(a2=-1150.0), "link a2 = -1150 mm"),
        (_bad_geometry(d6=-5.0), "link d6 = -5 mm"),
        (_bad_joint(2, min_deg=10.0, max_deg=10.0), "joint A3 has an empty range 10..10"),
        (_bad_joint(0, speed_deg_s=0.0), "joint A1 speed 0"),
        (_bad_joint(4, accel_deg_s2=-1.0), "joint A5 acceleration -1"),
    ],
)
def test_bad_model_data_is_refused_in_one_line(model, message):
    with pytest.raises(InputError) as e:
        checked(model, "robot model X")
    assert message in str(e.value) and "\n" not in str(e.value)


def test_the_urdf_of_a_kr210_reads_as_the_built_in_model_and_its_fk_matches():
    yourdfpy = pytest.importorskip("yourdfpy")
    from plyteam.core.robot.urdf import load_urdf

    arm = load_urdf(URDF, JOINTS, "cell test")
    assert np.allclose(dataclasses.astuple(arm.model.geometry), dataclasses.astuple(KR210_R2700_2.geometry))
    for mine, theirs in zip(arm.model.joints, KR210_R2700_2.joints, strict=True):
        assert (mine.min_deg, mine.max_deg, mine.speed_deg_s) == pytest.approx(
            (theirs.min_deg, theirs.max_deg, theirs.speed_deg_s)
        )
    # the library's own forward kinematics of the file against the built-in model's closed form
    robot = yourdfpy.URDF.load(str(URDF), load_meshes=False)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = np.array([rng.uniform(j.min_deg, j.max_deg) for j in KR210_R2700_2.joints])
        robot.update_cfg(arm.to_urdf(q))
        tf = robot.get_transform("flange", robot.base_link)
        mine = k.fk(KR210_R2700_2, q)
        assert np.allclose(tf[:3, 3] * 1000, mine[:3, 3], atol=1e-6)
        assert np.allclose(tf[:3, 0], mine[:3, 0], atol=1e-9)  # ROS-I flange: X out of the flange


def _urdf_text(**replace):
    text = URDF.read_text()
    for a, b in replace.items():
        text = text.replace(a, b)
    return text


@pytest.mark.parametrize(
    "text, joints, message",
    [
        (  # link_3 hangs from link_2 and, through a second joint, from link_5: a loop
            _urdf_text(
                **{
                    "</robot>": '<joint name="closing" type="fixed"><parent link="link_5"/>'
                    '<child link="link_3"/></joint></robot>'
                }
            ),
            JOINTS,
            "kinematic loop",
        ),
        (_urdf_text(), [*JOINTS[:5], "joint_7"], "has no joint 'joint_7' for A6"),
        (
            _urdf_text(**{'lower="-2.0943951023931953" upper="2.9321531433504737"': 'lower="1" upper="1"'}),
            JOINTS,
            "joint 'joint_3' (A3) has an empty range",
        ),
        (_urdf_text(**{'xyz="0 0 -1.22"': 'xyz="0 0.3 -1.22"'}), JOINTS, "do not meet in one point"),
    ],
)
def test_a_bad_urdf_is_refused_in_one_line(tmp_path, text, joints, message):
    pytest.importorskip("yourdfpy")
    from plyteam.core.robot.urdf import load_urdf

    path = tmp_path / "arm.urdf"
    path.write_text(text)
    with pytest.raises(InputError) as e:
        load_urdf(path, joints, "cell test")
    assert message in str(e.value) and "\n" not in str(e.value)


def _sample(tmp_path: Path, model) -> Path:
    folder = tmp_path / "book"
    shutil.copytree(ROOT / "samples" / "semicylinder", folder)
    cell = json.loads((folder / "cell.json").read_text())
    cell["robots"][0]["model"] = model
    (folder / "cell.json").write_text(json.dumps(cell))
    return folder


def test_a_cell_names_its_models(tmp_path):
    pytest.importorskip("yourdfpy")
    folder = _sample(tmp_path, "KR 240 R2900-2")
    shutil.copy(URDF, folder / "kr210.urdf")
    cell = json.loads((folder / "cell.json").read_text())
    cell["robots"][1]["model"] = {"urdf": "kr210.urdf", "joints": JOINTS, "accelerations_deg_s2": [100] * 6}
    del cell["robots"][1]["reach_mm"]  # the sample's 2900 would contradict the KR 210's 2700: a model's own
    (folder / "cell.json").write_text(json.dumps(cell))
    c = load_cell(folder / "cell.json")
    assert c.robots[0].model.name == "KR 240 R2900-2"
    assert c.robots[1].model.geometry.a2 == pytest.approx(1150)
    assert c.robots[0].reach_mm == 2900.0 and c.robots[1].reach_mm == pytest.approx(2700)  # the models' reach
    assert [j.accel_deg_s2 for j in c.robots[1].model.joints] == [100] * 6
    assert c.robots[0].track.speed_mm_s == 500.0 and c.robots[0].track.accel_mm_s2 == 1000.0
    assert load_cell(ROOT / "samples" / "semicylinder" / "cell.json").robots[0].model is None  # as before


@pytest.mark.parametrize(
    "model, message",
    [
        ("KR 999", "unknown robot model 'KR 999' \\(known: 'KR 210 R2700-2', 'KR 240 R2900-2'"),
        ({"urdf": "missing.urdf", "joints": JOINTS}, "missing.urdf: file not found"),
        (42, "'model' must be a model name"),
    ],
)
def test_a_bad_model_in_the_cell_exits_2_with_one_line_and_no_output(tmp_path, capsys, model, message):
    import re

    folder = _sample(tmp_path, model)
    out = tmp_path / "out" / "analysis.json"
    out.parent.mkdir()
    assert main(["analyze", str(folder / "plybook.json"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "robot R1" in err and "Traceback" not in err, err
    assert re.search(message, err), err
    assert list(out.parent.iterdir()) == []
