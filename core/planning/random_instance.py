"""Random two-robot instances shaped like the lay-up cell, for property tests and benchmarks.

Plies get the option mix the analysis produces (one gripper of either robot, two grippers of one robot,
a team of both), durations in the cell's ranges, a layered dependency matrix (later plies over earlier
overlapping ones), drop positions along the tool axis and region boxes; nothing here is read back from
a real analysis, so it only serves where the structure matters, not the exact figures.
"""

from __future__ import annotations

import random

from ..model.instance import Instance, Option, Region

ROBOTS = ("R1", "R2")


def random_instance(
    n: int,
    seed: int = 0,
    *,
    team_share: float = 0.3,
    dependency_p: float = 0.15,
    safety_distance_mm: float = 0.0,
    axes_may_cross: bool = True,
    tool_length_mm: float = 3000.0,
    table_axis_mm: tuple[float, float] = (-600.0, -400.0),
) -> Instance:
    """``n`` plies; about ``team_share`` of them need both robots."""
    rng = random.Random(seed)
    plies = tuple(f"P{i + 1:03d}" for i in range(n))
    table = table_axis_mm
    options, regions = [], []
    for _ in plies:
        x = rng.uniform(0.0, tool_length_mm)
        size = rng.uniform(150.0, 900.0)
        regions.append(Region((x - size / 2, -size / 2, 0.0), (x + size / 2, size / 2, 200.0)))
        pick = round(rng.uniform(3.0, 8.0), 3)
        base = round(rng.uniform(8.0, 20.0), 3)
        travel = lambda r, x=x: abs(x - table[ROBOTS.index(r)]) / 500.0  # noqa: E731
        opts: list[Option] = []
        if rng.random() < team_share:
            opts.append(
                Option(
                    0,
                    ROBOTS,
                    ("R1.G1", "R2.G1"),
                    "team",
                    pick + 1.0,
                    round(base + max(travel(r) for r in ROBOTS) + 4.0, 3),
                    tuple(round(travel(r) + rng.uniform(2.0, 4.0), 3) for r in ROBOTS),
                    (x - size / 4, x + size / 4),
                    gripper_robots=ROBOTS,
                )
            )
        else:
            for r in ROBOTS:
                ret = round(travel(r) + rng.uniform(2.0, 4.0), 3)
                opts.append(
                    Option(
                        len(opts),
                        (r,),
                        (f"{r}.G1",),
                        "single",
                        pick,
                        round(base + travel(r), 3),
                        (ret,),
                        (x,),
                    )
                )
                if rng.random() < 0.5:
                    opts.append(
                        Option(
                            len(opts),
                            (r,),
                            (f"{r}.G1", f"{r}.G2"),
                            "pair",
                            pick + 0.5,
                            round(base + travel(r) - rng.uniform(0.0, 3.0), 3),
                            (ret,),
                            (x,),
                        )
                    )
            if rng.random() < 0.3:
                opts.append(
                    Option(
                        len(opts),
                        ROBOTS,
                        ("R1.G1", "R2.G1"),
                        "team",
                        pick + 1.0,
                        round(base + max(travel(r) for r in ROBOTS) - 2.0, 3),
                        tuple(round(travel(r) + 2.0, 3) for r in ROBOTS),
                        (x - 50.0, x + 50.0),
                        gripper_robots=ROBOTS,
                    )
                )
        options.append(tuple(opts))
    precedence = tuple(
        (plies[i], plies[j])
        for j in range(n)
        for i in range(j)
        if regions[i].distance(regions[j]) == 0.0 and rng.random() < dependency_p * 4
    )
    return Instance(
        f"random-{n}-{seed}",
        ROBOTS,
        plies,
        tuple(options),
        precedence,
        table_axis_mm=table,
        regions=tuple(regions),
        safety_distance_mm=safety_distance_mm,
        axes_may_cross=axes_may_cross,
    )
