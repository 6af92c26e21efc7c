"""CPU time of the rig keys (``core.motion``: waypoints, then ``rig_keys`` per robot) of one plan, and a
dump of every array they produce, to check that a faster key computation gives the same keys.

    .venv/bin/python benchmarks/bench_rig_keys.py PLAN [--cell CELL] [--keys sim|export]
        [--dump OUT.npz | --compare REF.npz]

``--keys export``: a key every 0.1 s (``plyteam export``'s); ``sim``: SimOptions' fps and time scale.
The dump holds per robot the trajectory's times, carriage, q, loc, quat, spread, bend and labels and
every ``RigKey``'s base, error_m and q (``rig_keys``, what the Blender rig writes, computed after
the timing: the trajectory reads ``key_table``); ``--compare`` prints the largest difference of each array (0:
bitwise equal) and whether the labels are equal.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np


def run(plan: Path, cell: Path | None, keys: str) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.core.motion import trajectory
    from plyteam.core.motion.layout import load_layout
    from plyteam.core.motion.rig import rig_keys
    from plyteam.core.motion.timeline import robot_waypoints

    opts = SimOptions()
    fps, scale = (10.0, 1.0) if keys == "export" else (float(opts.fps), opts.time_scale)
    layout = load_layout(plan, cloth=False, cell_path=cell)
    c0, w0 = time.process_time(), time.perf_counter()
    wps = robot_waypoints(layout, opts.settle_s, scale / fps)
    c1, w1 = time.process_time(), time.perf_counter()
    trajs = {r.id: trajectory.Trajectory.of(r, wps[r.id], fps, scale) for r in layout.robots}
    c2, w2 = time.process_time(), time.perf_counter()
    spf = scale / fps
    arrays: dict[str, np.ndarray] = {}
    for r in layout.robots:
        t = trajs[r.id]
        for name in ("times", "carriage", "q", "loc", "quat", "spread", "bend"):
            arrays[f"{r.id}.{name}"] = getattr(t, name)
        arrays[f"{r.id}.labels"] = np.array(t.labels)
        ks = rig_keys(r, trajectory.geometry_of(r), wps[r.id], lambda t: 1 + int(round(t / spf)))
        arrays[f"{r.id}.key_base"] = np.array([k.base for k in ks])
        arrays[f"{r.id}.key_error"] = np.array([k.error_m for k in ks])
        arrays[f"{r.id}.key_q"] = np.array([k.q for k in ks])
    times = {
        "waypoints_cpu": c1 - c0,
        "waypoints_wall": w1 - w0,
        "keys_cpu": c2 - c1,
        "keys_wall": w2 - w1,
        "keys": " / ".join(str(len(trajs[r.id].times)) for r in layout.robots),
    }
    return arrays, times


def compare(arrays: dict[str, np.ndarray], ref: dict[str, np.ndarray]) -> bool:
    same = set(arrays) == set(ref)
    for name in sorted(ref):
        a, b = arrays.get(name), ref[name]
        if a is None or a.shape != b.shape:
            print(f"{name}: shape {None if a is None else a.shape} != {b.shape}")
            same = False
        elif a.dtype.kind in "US":
            eq = bool(np.array_equal(a, b))
            print(f"{name}: {'equal' if eq else 'DIFFERENT'}")
            same &= eq
        else:
            d = float(np.max(np.abs(a - b))) if a.size else 0.0
            bit = bool(np.array_equal(a, b))
            print(f"{name}: max abs diff {d:.3g}{' (bitwise equal)' if bit else ''}")
            same &= bit
    return same


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("plan", type=Path)
    ap.add_argument("--cell", type=Path)
    ap.add_argument("--keys", choices=("sim", "export"), default="export")
    ap.add_argument("--dump", type=Path)
    ap.add_argument("--compare", type=Path)
    a = ap.parse_args()
    arrays, times = run(a.plan, a.cell, a.keys)
    print(
        f"{a.plan.name} keys={a.keys} cell={a.cell.name if a.cell else '-'} load {os.getloadavg()[0]:.1f}: "
        f"keys a robot {times['keys']}; waypoints {times['waypoints_cpu']:.2f} s CPU "
        f"({times['waypoints_wall']:.2f} wall), keys {times['keys_cpu']:.2f} s CPU ({times['keys_wall']:.2f} wall)",
        flush=True,
    )
    if a.dump:
        np.savez(a.dump, **arrays)
    if a.compare:
        ref = dict(np.load(a.compare))
        print("bitwise equal" if compare(arrays, ref) else "NOT bitwise equal")


if __name__ == "__main__":
    main()
