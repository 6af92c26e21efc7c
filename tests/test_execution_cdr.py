"""The numpy CDR writer of a JointTrajectory (core/execution/cdr.py) against rosbags' own serializer and
reader, and the bulk fixed-point CSV text (core/execution/fixed.py) against Python's % formatting."""

from __future__ import annotations

import numpy as np
import pytest
from plyteam.core.execution import cdr, fixed, outputs

rosbags = pytest.importorskip("rosbags")


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _reference(ts, frame: str, names, times, pos) -> bytes:
    """The message built point by point from rosbags' classes and serialized by rosbags."""
    t = ts.types
    points = []
    for k, s in enumerate(times):
        sec = int(np.floor(s))
        points.append(
            t["trajectory_msgs/msg/JointTrajectoryPoint"](
                positions=np.array(pos[k], float),
                velocities=np.array([], float),
                accelerations=np.array([], float),
                effort=np.array([], float),
                time_from_start=t["builtin_interfaces/msg/Duration"](sec, int(round((s - sec) * 1e9))),
            )
        )
    msg = t["trajectory_msgs/msg/JointTrajectory"](
        header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](0, 0), frame_id=frame),
        joint_names=list(names),
        points=points,
    )
    return bytes(ts.serialize_cdr(msg, "trajectory_msgs/msg/JointTrajectory"))


# frame ids of 7 and 8 characters: the points then start 4 past and at an 8-byte boundary (the first
# point's positions padded by 4 bytes in the second case)
@pytest.mark.parametrize("frame", ["R1_base", "R12_base", ""])
def test_a_three_point_trajectory_is_rosbags_bytes(frame):
    ts = _typestore()
    times = np.array([0.0, 0.012, 2.9999999999])  # the last one's nanoseconds round up to 1e9
    pos = np.array(
        [[0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 1.25], [1, 2, 3, 4, 5, 6, 7], [-1e-9, 0, 0, 0, 0, 0, 3.5]]
    )
    names = outputs.ROS_JOINTS
    got = cdr.joint_trajectory(frame, names, times, pos)
    assert got == _reference(ts, frame, names, times, pos)
    msg = ts.deserialize_cdr(got, "trajectory_msgs/msg/JointTrajectory")
    assert msg.header.frame_id == frame
    assert msg.joint_names == list(names)
    assert [(p.time_from_start.sec, p.time_from_start.nanosec) for p in msg.points] == [
        (0, 0),
        (0, 12_000_000),
        (2, 1_000_000_000),
    ]
    assert np.array_equal(np.array([p.positions for p in msg.points]), pos)
    assert all(len(p.velocities) == len(p.effort) == 0 for p in msg.points)


def test_no_points_and_one_joint_are_rosbags_bytes():
    ts = _typestore()
    empty = cdr.joint_trajectory("R1_base", ["a"], np.zeros(0), np.zeros((0, 1)))
    assert empty == _reference(ts, "R1_base", ["a"], [], [])
    one = cdr.joint_trajectory("b", ["a"], np.array([1.5, 2.5]), np.array([[1.0], [2.0]]))
    assert one == _reference(ts, "b", ["a"], [1.5, 2.5], [[1.0], [2.0]])


def test_a_long_trajectory_written_to_a_bag_reads_back_with_rosbags(tmp_path):
    from rosbags.rosbag2 import Reader

    n = 30_000
    times = np.arange(n) * 0.012
    rng = np.random.default_rng(7)
    axes = np.column_stack([rng.uniform(-180, 180, (n, 6)), rng.uniform(0, 9000, n)])
    events = [(1.0, "R1.G1", True), (200.0, "R1.G1", False)]
    outputs.write_bag(tmp_path / "bag", {"R1": (times, axes, events)}, "a warning")
    ts = _typestore()
    got = {}
    with Reader(tmp_path / "bag") as reader:
        for conn, stamp, raw in reader.messages():
            got.setdefault(conn.topic, []).append((stamp, ts.deserialize_cdr(raw, conn.msgtype)))
    assert sorted(got) == ["/R1/gripper/R1_G1", "/R1/joint_trajectory", "/plyteam/warning"]
    assert got["/plyteam/warning"][0][1].data == "a warning"
    assert [(s, m.data) for s, m in got["/R1/gripper/R1_G1"]] == [
        (1_000_000_000, True),
        (200_000_000_000, False),
    ]
    ((_, msg),) = got["/R1/joint_trajectory"]
    assert msg.header.frame_id == "R1_base" and len(msg.points) == n
    pos = np.array([p.positions for p in msg.points])
    assert np.array_equal(pos[:, :6], np.radians(axes[:, :6]))
    assert np.array_equal(pos[:, 6], axes[:, 6] / 1000.0)
    stamps = np.array([p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in msg.points])
    assert np.array_equal(stamps, np.arange(n) * 12_000_000)


def _percent(x, d):
    return "".join((f"%.{d}f\n" % v) if d else ("%d\n" % v) for v in x.tolist())  # noqa: UP031


def test_fixed_point_text_is_the_percent_formats_characters():
    rng = np.random.default_rng(3)
    ties = [
        0.0,
        -0.0,
        9.99995,
        99.99995,
        0.00005,
        -0.00005,
        1.03125,
        2.5,
        0.0625,
        9999.99995,
        1e4,
        123456.78905,
    ]
    cols = [
        rng.normal(0, 300, 5000),
        np.round(rng.normal(0, 50, 5000), 4) + rng.choice([0.0, 5e-5, -5e-5, 1e-12], 5000),  # near ties
        np.array(ties * 400),
        np.arange(5000) * 0.012,
    ]
    for x in cols:
        for d in (1, 3, 4):
            assert fixed.table([(x, d)]) == _percent(x, d)
    flags = np.array([0.0, 1.0, -0.0, -0.4, 2.9, -3.7] * 10)
    assert fixed.table([(flags, 0)]) == _percent(flags, 0)  # %d truncates: -0.4 -> 0, -3.7 -> -3


def test_fixed_point_rows_join_their_columns():
    a, b = np.array([1.23456, -0.5, 0.0]), np.array([1.0, 0.0, 1.0])
    assert fixed.table([(a, 3), (a, 4), (b, 0)]) == "1.235,1.2346,1\n-0.500,-0.5000,0\n0.000,0.0000,1\n"
    with pytest.raises(ValueError, match="non-finite"):
        fixed.table([(np.array([np.nan]), 3)])
