"""Hand-made scheduling options and regions shared by the planning and schedule tests."""

from __future__ import annotations

from plyteam.core.model.instance import Option, Region

R = ("R1", "R2")


def single(
    i: int, robot: str, pick: float = 2.0, place: float = 10.0, ret: float = 4.0, axis: float | None = None
) -> Option:
    """One robot, its first gripper; ``axis`` its linear-axis position (none: no spatial data)."""
    return Option(
        i, (robot,), (f"{robot}.G1",), "single", pick, place, (ret,), () if axis is None else (axis,)
    )


def team(
    i: int, pick: float, place: float, rets: tuple[float, float], axes: tuple[float, float] | None = None
) -> Option:
    """Both robots, one gripper each."""
    return Option(i, R, ("R1.G1", "R2.G1"), "team", pick, place, tuple(rets), () if axes is None else axes)


def box(x0: float, x1: float) -> Region:
    """A drop region spanning x0..x1 along the tool axis (100 mm wide and high)."""
    return Region((x0, 0.0, 0.0), (x1, 100.0, 100.0))
