"""The CDR (XCDR1, little endian) bytes of one ``trajectory_msgs/msg/JointTrajectory``, written with numpy.

A 120-ply plan's trajectory has ~640 000 points a robot; rosbags' serializer wants one Python message
object a point (~50 s for the two robots). The message's layout is fixed, so the points are one numpy
record array: after the first point every point starts 4 bytes past an 8-byte boundary (the point ends
with three empty sequences' counts and a Duration, 20 bytes after its 8-aligned positions), so every
point but possibly the first is the same 4 + 8n + 12 + 8 bytes with no padding. Equal byte for byte to
``rosbags``' ``serialize_cdr`` (tests/test_execution_cdr.py); velocities, accelerations and efforts are
empty, the header's stamp is 0.
"""

from __future__ import annotations

import struct

import numpy as np

#: CDR little endian encapsulation header (representation id 0x0001, options 0)
ENCAPSULATION = b"\x00\x01\x00\x00"


class _Body:
    """The message after the encapsulation header: CDR aligns relative to its start."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def align(self, n: int) -> None:
        self.buf += b"\x00" * (-len(self.buf) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def string(self, s: str) -> None:
        b = s.encode()
        self.u32(len(b) + 1)
        self.buf += b + b"\x00"


def stamps(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sec, nanosec) of each time (s): floor, and the rest rounded half to even to the nanosecond."""
    sec = np.floor(times)
    return sec.astype(np.int64), np.rint((times - sec) * 1e9).astype(np.int64)


def joint_trajectory(frame_id: str, joint_names, times: np.ndarray, positions: np.ndarray) -> bytes:
    """The serialized message: header (stamp 0, ``frame_id``), ``joint_names`` and a point per row of
    ``positions`` (n values, float64) at ``time_from_start`` ``times`` (s, non-negative)."""
    times = np.asarray(times, np.float64)
    positions = np.ascontiguousarray(positions, np.float64)
    if positions.ndim != 2 or len(positions) != len(times):
        raise ValueError(f"positions {positions.shape} for {len(times)} times")
    body = _Body()
    body.buf += struct.pack("<iI", 0, 0)
    body.string(frame_id)
    body.u32(len(joint_names))
    for name in joint_names:
        body.string(name)
    body.u32(len(times))
    n = positions.shape[1]
    rec = np.dtype(
        [("count", "<u4"), ("positions", "<f8", (n,)), ("empty", "<u4", (3,)), ("sec", "<i4"), ("ns", "<u4")]
    )
    points = np.zeros(len(times), rec)
    points["count"] = n
    points["positions"] = positions
    sec, ns = stamps(times)
    points["sec"], points["ns"] = sec, ns
    raw = points.view(np.uint8)  # joined below without a copy of its own (46 MB a 120-ply robot)
    if len(times) and n and len(body.buf) % 8 == 0:  # the first point's positions need 4 bytes of padding
        return b"".join([ENCAPSULATION, body.buf, raw[:4], b"\x00" * 4, raw[4:]])
    return b"".join([ENCAPSULATION, body.buf, raw])
