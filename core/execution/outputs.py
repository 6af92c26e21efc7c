"""The timed joint trajectories as CSV (one file a robot) and as a ROS 2 bag (MCAP, via ``rosbags``).

The trajectory is the controller model's run of the program at 100 % override, sampled at the
interpolation cycle (:data:`~.program.CYCLE_S`); joints in radians for ROS (``joint_a1``..``joint_a6``
as in KUKA's ROS 2 descriptions, ``joint_e1`` in metres), degrees and millimetres in the CSV.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..base.errors import InputError
from ..robot.model import JOINTS

ROS_JOINTS = tuple(f"joint_{j.lower()}" for j in JOINTS) + ("joint_e1",)


def csv_text(times: np.ndarray, axes: np.ndarray, vacuum: dict[str, np.ndarray], warning: str | None) -> str:
    head = [f"# WARNING: {warning}"] if warning else []
    cols = ["t_s", *(f"{j}_deg" for j in JOINTS), "E1_mm", *(f"{g}_vacuum" for g in vacuum)]
    # one %-format a row over plain floats (a 120-ply plan has over a million rows)
    fmt = ",".join(["%.3f", *["%.4f"] * axes.shape[1], *["%d"] * len(vacuum)])
    table = np.column_stack([times, axes, *(vacuum[g].astype(float) for g in vacuum)]).tolist()
    return "\n".join([*head, ",".join(cols), *(fmt % tuple(row) for row in table)]) + "\n"


def vacuum_states(
    times: np.ndarray, outputs: list[tuple[float, str, bool]], grippers
) -> dict[str, np.ndarray]:
    """Per gripper: on (1) or off at every sample, from the run's output events (the last event at or
    before a sample holds: one search over the events, not a pass over the samples per event)."""
    out = {}
    for g in grippers:
        events = sorted((t, on) for t, gid, on in outputs if gid == g)
        if not events:
            out[g] = np.zeros(len(times), bool)
            continue
        at = np.array([t for t, _ in events]) - 1e-9
        on = np.array([v for _, v in events], bool)
        k = np.searchsorted(at, times, side="right") - 1
        out[g] = np.where(k >= 0, on[np.maximum(k, 0)], False)
    return out


def _stamp(t: float):
    sec = math.floor(t)
    return sec, int(round((t - sec) * 1e9))


def write_bag(
    folder: Path, runs: dict[str, tuple[np.ndarray, np.ndarray, list]], warning: str | None
) -> None:
    """A rosbag2 (MCAP) in ``folder``: ``/<robot>/joint_trajectory`` (one JointTrajectory, a point per
    cycle), ``/<robot>/gripper/<id>`` (std_msgs/Bool at each vacuum change) and, with ``--force``,
    ``/plyteam/warning`` (std_msgs/String)."""
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise InputError("--format rosbag needs the 'rosbags' package (pip install 'plyteam[ros]')") from None
    ts = get_typestore(Stores.ROS2_HUMBLE)
    jt, jtp = (
        ts.types["trajectory_msgs/msg/JointTrajectory"],
        ts.types["trajectory_msgs/msg/JointTrajectoryPoint"],
    )
    header, stamp, duration = (
        ts.types["std_msgs/msg/Header"],
        ts.types["builtin_interfaces/msg/Time"],
        ts.types["builtin_interfaces/msg/Duration"],
    )
    boolean, string = ts.types["std_msgs/msg/Bool"], ts.types["std_msgs/msg/String"]
    empty = np.array([], float)
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        if warning:
            c = w.add_connection("/plyteam/warning", "std_msgs/msg/String", typestore=ts)
            w.write(c, 0, ts.serialize_cdr(string(data=warning), "std_msgs/msg/String"))
        for rid, (times, axes, outputs) in runs.items():
            pos = np.radians(axes[:, :6])
            pos = np.hstack([pos, axes[:, 6:7] / 1000.0])
            points = [
                jtp(
                    positions=pos[i].copy(),
                    velocities=empty,
                    accelerations=empty,
                    effort=empty,
                    time_from_start=duration(*_stamp(float(t))),
                )
                for i, t in enumerate(times)
            ]
            msg = jt(
                header=header(stamp=stamp(0, 0), frame_id=f"{rid}_base"),
                joint_names=list(ROS_JOINTS),
                points=points,
            )
            c = w.add_connection(
                f"/{rid}/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", typestore=ts
            )
            w.write(c, 0, ts.serialize_cdr(msg, "trajectory_msgs/msg/JointTrajectory"))
            conns = {}
            for t, g, on in sorted(outputs):
                if g not in conns:
                    conns[g] = w.add_connection(
                        f"/{rid}/gripper/{g.replace('.', '_')}", "std_msgs/msg/Bool", typestore=ts
                    )
                w.write(
                    conns[g], int(round(t * 1e9)), ts.serialize_cdr(boolean(data=on), "std_msgs/msg/Bool")
                )
