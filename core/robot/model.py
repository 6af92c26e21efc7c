"""What a robot model is: link geometry, six joints with ranges, speeds and accelerations, a linear track.

Millimetres, degrees and seconds throughout, in KUKA's conventions (docs/robots.md, "Conventions"):
the base frame sits on the A1 axis at the mounting face, Z up, X forward at A1 = 0. In the zero pose
(all joints 0) the upper arm points forward horizontally from A2, the forearm continues it, and the flange
frame is parallel to the base frame with its X out of the flange. The geometry is the six dimensions of
KUKA's dimension drawings; every spherical-wrist 6R arm of this shape (KUKA, ABB, FANUC, Yaskawa with a
vertical A1 and parallel A2/A3) fits it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..base.errors import InputError

JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")
E1 = "E1"
#: no joint of a real arm turns further than this either way (A4/A6 of a KUKA: ±350°)
MAX_TURN_DEG = 360.0
#: the largest arm dimension a model may give (mm): no industrial arm is 20 m long
MAX_LINK_MM = 20_000.0


@dataclass(frozen=True)
class ArmGeometry:
    """The dimension drawing's six offsets (mm).

    ``a1``: A1 axis to A2, horizontal; ``d1``: A2 above the mounting face; ``a2``: A2 to A3;
    ``a3``: A3 to the A4 axis, perpendicular to the forearm (up in the zero pose; may be negative);
    ``d4``: A3 to the wrist centre (A4 ∩ A5) along the forearm; ``d6``: wrist centre to the flange.
    """

    a1: float
    d1: float
    a2: float
    a3: float
    d4: float
    d6: float

    @property
    def forearm(self) -> float:
        """A3 to the wrist centre in a straight line (mm)."""
        return math.hypot(self.d4, self.a3)

    @property
    def wrist_reach(self) -> float:
        """Largest distance of the wrist centre from A2 (mm): upper arm and forearm in line."""
        return self.a2 + self.forearm


@dataclass(frozen=True)
class Joint:
    """One rotary axis: its range (deg), maximum speed (deg/s) and the acceleration the timing assumes."""

    name: str
    min_deg: float
    max_deg: float
    speed_deg_s: float
    accel_deg_s2: float

    def holds(self, value_deg: float, tol: float = 1e-9) -> bool:
        return self.min_deg - tol <= value_deg <= self.max_deg + tol


@dataclass(frozen=True)
class Track:
    """The linear axis E1 (a KUKA KL track): carriage range (mm), speed (mm/s), acceleration (mm/s²)."""

    min_mm: float
    max_mm: float
    speed_mm_s: float
    accel_mm_s2: float


@dataclass(frozen=True)
class ArmModel:
    """A six-axis arm: geometry, joints A1..A6 in order, and where each figure comes from."""

    name: str
    geometry: ArmGeometry
    joints: tuple[Joint, ...]
    source: str = ""

    def joint(self, name: str) -> Joint:
        return self.joints[JOINTS.index(name)]


def checked(model: ArmModel, where: str) -> ArmModel:
    """``model`` if its data can describe a real arm, else :class:`InputError` naming the field.

    A zero or negative link, an empty joint range, a range beyond ±360°, or a speed or acceleration that is not positive would make the kinematics or the
    timing meaningless, so they are refused where the model enters.
    """
    g = model.geometry
    for field in ("a1", "d1", "a2", "d4", "d6"):
        v = getattr(g, field)
        positive = field in ("a2", "d4")  # the two arm links; the offsets may be zero
        if not math.isfinite(v) or v < 0 or (positive and v == 0) or v > MAX_LINK_MM:
            need = "positive" if positive else "zero or positive"
            raise InputError(
                f"{where}: link {field} = {v:g} mm is not a link length ({need}, at most {MAX_LINK_MM:g} mm)"
            )
    if not math.isfinite(g.a3) or abs(g.a3) > MAX_LINK_MM:
        raise InputError(f"{where}: link a3 = {g.a3:g} mm is not a real offset")
    if len(model.joints) != 6 or tuple(j.name for j in model.joints) != JOINTS:
        raise InputError(f"{where}: needs the six joints {', '.join(JOINTS)} in order")
    for j in model.joints:
        if not (math.isfinite(j.min_deg) and math.isfinite(j.max_deg)) or j.min_deg >= j.max_deg:
            raise InputError(f"{where}: joint {j.name} has an empty range {j.min_deg:g}..{j.max_deg:g} deg")
        if j.min_deg < -MAX_TURN_DEG or j.max_deg > MAX_TURN_DEG:
            raise InputError(
                f"{where}: joint {j.name} range {j.min_deg:g}..{j.max_deg:g} deg goes beyond ±{MAX_TURN_DEG:g} deg"
            )
        for what, v, unit in (("speed", j.speed_deg_s, "deg/s"), ("acceleration", j.accel_deg_s2, "deg/s2")):
            if not math.isfinite(v) or v <= 0:
                raise InputError(f"{where}: joint {j.name} {what} {v:g} {unit} must be positive")
    return model


def checked_track(track: Track, where: str) -> Track:
    """``track`` if its range is not empty and its speed and acceleration are positive."""
    if not track.min_mm < track.max_mm:
        raise InputError(f"{where}: E1 has an empty range {track.min_mm:g}..{track.max_mm:g} mm")
    for what, v, unit in (("speed", track.speed_mm_s, "mm/s"), ("acceleration", track.accel_mm_s2, "mm/s2")):
        if not math.isfinite(v) or v <= 0:
            raise InputError(f"{where}: E1 {what} {v:g} {unit} must be positive")
    return track
