"""Small plyteam.plan/2 documents (the current schema) for the simulation tests, computed from a real plybook.

Grips sit on the flat pattern (uv) along its long side, drops are the same uv points on the draped mesh
(normal from the mesh, direction along the long side), the table pose centres the pattern on the table.
Times are sequential cycles per robot. This keeps the bpy tests independent of the planners.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import load_plybook
from plyteam.core.model.plan import SCHEMA_ID, validate

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "semicylinder" / "plybook.json"


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    n = np.zeros_like(v)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    if n[:, 2].mean() < 0:
        n = -n
    return n


def _pose(ply, uv_pt, along_uv, table_off, table_z):
    i = int(np.argmin(np.linalg.norm(ply.uv - uv_pt, axis=1)))
    n = _vertex_normals(ply.vertices, ply.faces)[i]
    # the drape's derivative along the pad (least squares over the vertices within 60 mm in uv): a
    # neighbouring vertex's direction would be off by the mesh's spacing over the distance (11° on P07)
    near = np.linalg.norm(ply.uv - ply.uv[i], axis=1) < 60.0
    jac = np.linalg.lstsq(ply.uv[near] - ply.uv[i], ply.vertices[near] - ply.vertices[i], rcond=None)[0]
    d = np.asarray(along_uv, float) @ jac
    d -= n * (d @ n)
    d /= np.linalg.norm(d)
    uv = ply.uv[i]
    grip = {
        "uv_mm": uv.tolist(),
        "angle_deg": float(np.degrees(np.arctan2(along_uv[1], along_uv[0]))),
        "position_mm": [float(uv[0] + table_off[0]), float(uv[1] + table_off[1]), table_z],
        "normal": [0.0, 0.0, 1.0],
        "direction": [float(along_uv[0]), float(along_uv[1]), 0.0],
    }
    drop = {
        "uv_mm": uv.tolist(),
        "position_mm": ply.vertices[i].tolist(),
        "normal": n.tolist(),
        "direction": d.tolist(),
        "bend_radius_mm": _bend_radius(ply, i, n, d),
    }
    return grip, drop


def _bend_radius(ply, i: int, n: np.ndarray, d: np.ndarray) -> float | None:
    """The drape's radius along the pad at the drop (what the analysis gives the snake): least squares
    of the normal offset −u²/(2R) over the draped vertices under a 600 × 150 mm pad; None = flat."""
    rel = ply.vertices - ply.vertices[i]
    u, v, w = rel @ d, rel @ np.cross(n, d), rel @ n
    m = (np.abs(u) < 300) & (np.abs(v) < 75)
    kappa = -2.0 * float(np.sum(w[m] * u[m] ** 2) / max(np.sum(u[m] ** 4), 1e-9))
    return None if abs(kappa) < 1e-5 else round(1.0 / kappa, 1)


def make_plan(
    out: Path,
    plies: list[str],
    robots: list[str],
    *,
    parallel: bool = False,
    pair: bool = True,
    plybook: Path = SAMPLE,
    spread: float = 0.3,
) -> dict:
    """Write a plan for ``plies`` (one robot each, cycling through ``robots``) and return it.

    A pair of grippers sits ``± spread`` × the pattern's long side from its centre.
    """
    book = load_plybook(plybook)
    cell = load_cell(book.default_cell)
    table = cell.table
    actions = []
    free = dict.fromkeys(robots, 0.0)
    table_free = 0.0
    for k, pid in enumerate(plies):
        ply = book.ply(pid)
        rid = robots[k % len(robots)]
        robot = cell.robot(rid)
        span = ply.uv.max(0) - ply.uv.min(0)
        long = 0 if span[0] >= span[1] else 1
        along = np.eye(2)[1 - long]  # gripper length across the long side (along the curvature)
        c = (ply.uv.min(0) + ply.uv.max(0)) / 2
        off = np.asarray(table.center_mm) - c
        z = table.top_mm + 1.0
        gids = [g.id for g in robot.grippers if g.type.kind == "snake"][: 2 if pair else 1]
        poses = []
        for n, gid in enumerate(gids):
            pt = c.copy()
            if len(gids) == 2:
                pt[long] += (-spread if n == 0 else spread) * span[long]
            g, d = _pose(ply, pt, along, off, z)
            poses.append(({"gripper": gid, **g}, {"gripper": gid, **d}))
        start = max(free[rid], table_free) if not parallel else max(free[rid], table_free)
        pick_s, place_s, ret_s = 8.0, 14.0, 8.0
        to = float(
            np.clip(ply.vertices[:, 0].mean() - robot.axis.origin_mm[0], robot.axis.min_mm, robot.axis.max_mm)
        )
        ta = robot.table_axis_mm
        base = {"ply": pid, "option": 0, "robots": [rid], "grippers": gids}
        actions.append(
            {
                **base,
                "kind": "pick",
                "start_s": start,
                "end_s": start + pick_s,
                "axis": {rid: {"from_mm": ta, "to_mm": ta}},
                "grips": [p[0] for p in poses],
            }
        )
        actions.append(
            {
                **base,
                "kind": "place",
                "start_s": start + pick_s,
                "end_s": start + pick_s + place_s,
                "axis": {rid: {"from_mm": ta, "to_mm": to}},
                "drops": [p[1] for p in poses],
            }
        )
        end = start + pick_s + place_s + ret_s
        actions.append(
            {
                **base,
                "kind": "return",
                "start_s": start + pick_s + place_s,
                "end_s": end,
                "axis": {rid: {"from_mm": to, "to_mm": ta}},
            }
        )
        free[rid] = end
        table_free = start + pick_s if parallel else end
    doc = {
        "schema": SCHEMA_ID,
        "name": "test",
        "approach": "test",
        "plybook": str(plybook),
        "cell": str(book.default_cell),
        "makespan_s": max(a["end_s"] for a in actions),
        "robots": robots,
        "plies": plies,
        "precedence": [],
        "assignment": dict.fromkeys(plies, 0),
        "actions": actions,
        "planner": {"engine": "none", "status": "test", "wall_s": 0.0},
    }
    validate(doc, str(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1))
    return doc


def trip_plan(source: dict, out: Path, index: int = 0) -> tuple[str, str]:
    """Write two-ply trip ``index`` (in time order) of a planned ``source`` document as a plan of its own
    and return its plies (first placed, second placed): only that trip's actions, moved to start at 0 s.
    ``source`` was written in ``out``'s folder (its plybook and cell paths are relative to it)."""
    second = sorted((a for a in source["actions"] if a.get("from_ply")), key=lambda a: a["start_s"])[index]
    trip = (second["from_ply"], second["ply"])
    actions = [a for a in source["actions"] if a["ply"] in trip]
    t0 = min(a["start_s"] for a in actions)
    actions = [{**a, "start_s": a["start_s"] - t0, "end_s": a["end_s"] - t0} for a in actions]
    doc = {
        **source,
        "makespan_s": max(a["end_s"] for a in actions),
        "plies": [p for p in source["plies"] if p in trip],
        "precedence": [e for e in source["precedence"] if e[0] in trip and e[1] in trip],
        "assignment": {p: o for p, o in source["assignment"].items() if p in trip},
        "actions": actions,
    }
    doc.pop("checks", None)
    doc.pop("baseline", None)
    validate(doc, str(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1))
    return trip


def hand_trip(out: Path, picked: tuple[str, str], first_placed: str, robot: str = "R2") -> dict:
    """A hand-made two-ply trip on ``robot``: pick ``picked[0]`` (gripper G1), pick ``picked[1]`` (G2)
    while the first stays held, place ``first_placed``, place the other from its drop, one return."""
    single = make_plan(out, list(picked), [robot], pair=False)
    act = {(a["kind"], a["ply"]): a for a in single["actions"]}
    a, b = picked
    s = b if first_placed == a else a
    g2 = f"{robot}.G2"
    for kind in ("pick", "place"):  # the second ply on the robot's other gripper
        x = act[(kind, b)]
        x["grippers"] = [g2]
        for pose in x.get("grips") or x.get("drops"):
            pose["gripper"] = g2
    ta = act[("pick", a)]["axis"][robot]["from_mm"]
    axis = {p: act[("place", p)]["axis"][robot]["to_mm"] for p in picked}
    times = [("pick", a, 0.0, 5.5), ("pick", b, 5.5, 11.0), ("place", first_placed, 11.0, 26.0)]
    times.append(("place", s, 26.0, 36.0))
    actions = []
    for kind, ply, t0, t1 in times:
        x = {**act[(kind, ply)], "start_s": t0, "end_s": t1}
        if kind == "place" and ply == s:
            x["from_ply"] = first_placed
            x["axis"] = {robot: {"from_mm": axis[first_placed], "to_mm": axis[s]}}
        actions.append(x)
    ret = {**act[("return", s)], "start_s": 36.0, "end_s": 46.0}
    ret["axis"] = {robot: {"from_mm": axis[s], "to_mm": ta}}
    actions.append(ret)
    doc = {**single, "schema": "plyteam.plan/2", "actions": actions, "makespan_s": 46.0}
    validate(doc, str(out))
    out.write_text(json.dumps(doc, indent=1))
    return doc
