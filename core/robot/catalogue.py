"""The built-in robots: real KUKA KR QUANTEC arms whose reach suits the samples (docs/robots.md).

Every figure is KUKA's, read from KUKA's ROS 2 support package ``kuka_robot_descriptions`` (repository
``kroshu/kuka_robot_descriptions``, package ``kuka_quantec_support``): the joint origins, ranges and speeds
of ``urdf/<model>_macro.xacro`` and the accelerations of ``config/<model>_joint_limits.yaml``. The
offsets agree with the dimension drawings' A1→A2 330 mm, A2 height 645 mm, and the nominal reach (wrist
centre) of the type name: 330 + 1150 + 1220 = 2700 mm, 330 + 1350 + 1220 = 2900 mm, 330 + 1350 + 1420 = 3100 mm.

Accelerations: KUKA's datasheets publish no joint accelerations (the controller derives them from the
load model). The figures here are those of KUKA's ROS 2 joint_limits files, whose derivation is not
documented; plyteam takes them as its timing assumption and says so (docs/robots.md, "Assumptions").
Speeds and accelerations are kept in the source's rad/s and rad/s² and converted once, so each figure can
be compared with its file.
"""

from __future__ import annotations

import math

from ..base.errors import InputError
from .model import JOINTS, ArmGeometry, ArmModel, Joint, Track, checked

_SOURCE = "KUKA kuka_robot_descriptions / kuka_quantec_support ({stem}_macro.xacro, {stem}_joint_limits.yaml)"


def _joints(ranges_deg, speeds_rad_s, accels_rad_s2) -> tuple[Joint, ...]:
    return tuple(
        Joint(name, lo, hi, math.degrees(v), math.degrees(a))
        for name, (lo, hi), v, a in zip(JOINTS, ranges_deg, speeds_rad_s, accels_rad_s2, strict=True)
    )


KR210_R2700_2 = ArmModel(
    name="KR 210 R2700-2",
    geometry=ArmGeometry(a1=330.0, d1=645.0, a2=1150.0, a3=115.0, d4=1220.0, d6=215.0),
    joints=_joints(
        # URDF limit lower/upper: ±3.22886 rad, -2.44346..-0.0872665, -2.09440..2.93215, ±6.10865, ±2.18166
        ((-185.0, 185.0), (-140.0, -5.0), (-120.0, 168.0), (-350.0, 350.0), (-125.0, 125.0), (-350.0, 350.0)),
        (2.0384, 1.9451, math.radians(112), math.radians(179), math.radians(172), math.radians(220)),
        (1.98271, 1.26288, 2.56508, 7.03857, 1.76397, 1.87268),
    ),
    source=_SOURCE.format(stem="kr210_r2700_2"),
)

KR240_R2900_2 = ArmModel(
    name="KR 240 R2900-2",
    # joint origins: A1 at 0.3056 + 0.3394 below A2 = 645; A2→A3 1.35; A3→A4 0.115 up, A4 0.828 + A5 0.392
    # along the forearm = 1220; A5→A6 0.1695 + flange 0.0705 = 240
    geometry=ArmGeometry(a1=330.0, d1=645.0, a2=1350.0, a3=115.0, d4=1220.0, d6=240.0),
    joints=_joints(
        # URDF limit lower/upper: ±3.22886, -2.44346..-0.0872665, -2.09440..2.93215, ±6.10865, ±2.13803
        ((-185.0, 185.0), (-140.0, -5.0), (-120.0, 168.0), (-350.0, 350.0), (-122.5, 122.5), (-350.0, 350.0)),
        (
            1.7976891295541595,
            1.6406094968746698,
            1.7453292519943295,
            2.9670597283903604,
            2.251474735072685,
            3.595378259108319,
        ),
        (
            1.5076999142030323,
            0.643365435800682,
            1.7066963864945546,
            5.061468327329231,
            5.143585062168162,
            6.231994863300119,
        ),
    ),
    source=_SOURCE.format(stem="kr240_r2900_2"),
)

KR210_R3100_2 = ArmModel(
    name="KR 210 R3100-2",
    # joint origins: A1→A2 0.33 out, 0.645 up; A2→A3 1.35; A3→A4 0.115 up, A4→A5 1.42 along the forearm;
    # A5→A6 and the flange 0.240: the longest forearm of the family (330 + 1350 + 1420 = 3100 mm)
    geometry=ArmGeometry(a1=330.0, d1=645.0, a2=1350.0, a3=115.0, d4=1420.0, d6=240.0),
    joints=_joints(
        # URDF limit lower/upper: ±3.22886, -2.44346..-0.0872665, -2.09440..2.93215, ±6.10865, ±2.13803
        ((-185.0, 185.0), (-140.0, -5.0), (-120.0, 168.0), (-350.0, 350.0), (-122.5, 122.5), (-350.0, 350.0)),
        (1.8326, 1.6406, 1.7453, 2.3726, 2.2460, 3.5933),
        (1.4647, 0.5173, 1.3139, 6.9234, 7.0213, 7.9141),
    ),
    source=_SOURCE.format(stem="kr210_r3100_2"),
)

MODELS: dict[str, ArmModel] = {
    m.name: checked(m, f"robot model {m.name}") for m in (KR210_R2700_2, KR240_R2900_2, KR210_R3100_2)
}

#: E1's acceleration when the cell's axis block gives none (mm/s²). KUKA publishes none for its KL tracks;
#: 1 m/s² is an assumption (0.1 g, a carriage carrying a 2.5 t robot), documented in docs/robots.md.
DEFAULT_TRACK_ACCEL_MM_S2 = 1000.0


def model_named(name: str, where: str) -> ArmModel:
    """The built-in model called ``name``; an unknown name is refused with the known ones listed."""
    try:
        return MODELS[name]
    except (KeyError, TypeError):
        known = ", ".join(repr(k) for k in MODELS)
        raise InputError(
            f'{where}: unknown robot model {name!r} (known: {known}; or {{"urdf": FILE}})'
        ) from None


def track(min_mm: float, max_mm: float, speed_mm_s: float, accel_mm_s2: float | None = None) -> Track:
    return Track(
        min_mm, max_mm, speed_mm_s, DEFAULT_TRACK_ACCEL_MM_S2 if accel_mm_s2 is None else accel_mm_s2
    )
