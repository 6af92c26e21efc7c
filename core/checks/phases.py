"""The phases of a robot's cycle on one ply, as the workspace model cuts them (core.checks.workspace).

Apart from the workspace rule so that the two ways of enveloping a phase (the straight links of
:mod:`.workspace`, the rig's bodies of :mod:`.rig_envelopes`) and the planners share one definition
without importing each other.
"""

from __future__ import annotations

from enum import StrEnum

SEGMENTS = 4  # a moving phase (transport, return) is split into this many envelopes along its time


class Phase(StrEnum):
    HOLD = "hold"
    TRANSPORT = "transport"
    DRAPE = "drape"
    RETURN = "return"


MOVING = (Phase.TRANSPORT, Phase.RETURN)
PhaseKey = tuple[str, int, str, Phase, int]  # (ply, option, robot, phase, segment of the phase)


def segments(phase: Phase) -> int:
    """How many envelopes a phase is cut into along its time."""
    return SEGMENTS if phase in MOVING else 1
