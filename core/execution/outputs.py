"""The timed joint trajectories as CSV (one file a robot) and as a ROS 2 bag (MCAP, via ``rosbags``).

The trajectory is the controller model's run of the program at 100 % override, sampled at the
interpolation cycle (:data:`~.program.CYCLE_S`); joints in radians for ROS (``joint_a1``..``joint_a6``
as in KUKA's ROS 2 descriptions, ``joint_e1`` in metres), degrees and millimetres in the CSV.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..base.errors import InputError
from ..robot.model import JOINTS
from . import cdr, fixed

ROS_JOINTS = tuple(f"joint_{j.lower()}" for j in JOINTS) + ("joint_e1",)


def csv_text(times: np.ndarray, axes: np.ndarray, vacuum: dict[str, np.ndarray], warning: str | None) -> str:
    head = [f"# WARNING: {warning}"] if warning else []
    cols = ["t_s", *(f"{j}_deg" for j in JOINTS), "E1_mm", *(f"{g}_vacuum" for g in vacuum)]
    # the same characters as "%.3f", "%.4f" and "%d" a value, formatted a column at a time (1.28 M rows)
    body = fixed.table(
        [(times, 3), *((axes[:, j], 4) for j in range(axes.shape[1])), *((vacuum[g], 0) for g in vacuum)]
    )
    return "\n".join([*head, ",".join(cols)]) + "\n" + body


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
    boolean, string = ts.types["std_msgs/msg/Bool"], ts.types["std_msgs/msg/String"]
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        if warning:
            c = w.add_connection("/plyteam/warning", "std_msgs/msg/String", typestore=ts)
            w.write(c, 0, ts.serialize_cdr(string(data=warning), "std_msgs/msg/String"))
        for rid, (times, axes, outputs) in runs.items():
            pos = np.empty((len(axes), 7))  # radians and metres, written in place (the same values)
            np.radians(axes[:, :6], out=pos[:, :6])
            np.divide(axes[:, 6:7], 1000.0, out=pos[:, 6:7])
            c = w.add_connection(
                f"/{rid}/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", typestore=ts
            )
            # one record array, not a message object a point (cdr.py; equal to rosbags' serializer)
            w.write(c, 0, cdr.joint_trajectory(f"{rid}_base", ROS_JOINTS, times, pos))
            conns = {}
            for t, g, on in sorted(outputs):
                if g not in conns:
                    conns[g] = w.add_connection(
                        f"/{rid}/gripper/{g.replace('.', '_')}", "std_msgs/msg/Bool", typestore=ts
                    )
                w.write(
                    conns[g], int(round(t * 1e9)), ts.serialize_cdr(boolean(data=on), "std_msgs/msg/Bool")
                )
