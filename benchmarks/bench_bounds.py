"""Worst-case inputs within (and just past) the limits: wall time and peak memory of `plyteam analyze`.

Writes the `bounds` section of docs/performance.md. Run: ``.venv/bin/python benchmarks/bench_bounds.py``.
Each case is one CLI process; its peak RSS comes from ``wait4``. Target (issue 12): every input of at
most 10 MB answered (analysed or refused) in at most 30 s and 2 GB.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from _report import machine, update_section  # noqa: E402
from analysis_helpers import cylinder_point, rect_ply, write_book  # noqa: E402
from plyteam.core.geometry import meshing  # noqa: E402


def many_plies(d: Path) -> Path:
    plies = [
        rect_ply(f"P{i}", i + 1, 100 + (i % 12) * 320, -900 + (i // 12 % 8) * 220, 700, 200, n=600)
        for i in range(500)
    ]
    return write_book(d, plies)


def dense_mesh(d: Path) -> Path:
    from shapely.geometry import box

    d.mkdir(parents=True)
    uv, faces = meshing.triangulate_polygon(box(0, -1000, 3000, 1000), 160_000)
    meshing.write_obj(d / "P.obj", cylinder_point(uv[:, 0] + 200, uv[:, 1]), faces, uv)
    return write_book(d, [{"id": "P", "sequence": 1, "material": {"name": "m"}, "mesh": "P.obj"}])


def dense_circle(d: Path) -> Path:
    t = np.linspace(0, 2 * np.pi, 10_000, endpoint=False)
    ply = rect_ply("C", 1, 800, -300, 1, 1)
    ply["outline"] = np.column_stack([300 + 300 * np.cos(t), 300 + 300 * np.sin(t)]).round(4).tolist()
    return write_book(d, [ply])


def zigzag(d: Path) -> Path:
    xs = np.linspace(0, 3000, 5000)
    top = [[float(x), 600.0 + (40.0 if i % 2 else 0.0)] for i, x in enumerate(xs)]
    ply = rect_ply("Z", 1, 200, -300, 1, 1)
    ply["outline"] = [[0, 0], [3000, 0], *top[::-1]]
    return write_book(d, [ply])


def ten_mb_json(d: Path) -> Path:
    path = write_book(d, [rect_ply("A", 1, 500, -200, 700, 300)])
    doc = json.loads(path.read_text())
    # under ``generator``, the one key a plybook may carry that plyteam does not read: a valid 9 MB book
    doc["generator"] = {"notes": [[i, i * 0.5, "x"] for i in range(380_000)]}
    path.write_text(json.dumps(doc))
    return path


def deep_nesting(d: Path) -> Path:
    path = write_book(d, [rect_ply("A", 1, 500, -200, 700, 300)])
    n = 4_000_000
    path.write_text('{"format": "plyteam.plybook/1", "x": ' + "[" * n + "]" * n + "}")
    return path


def dev_zero_cell(d: Path) -> Path:
    d.mkdir(parents=True)
    (d / "cell.json").symlink_to("/dev/zero")
    return _with_cell(d)


def _with_cell(d: Path) -> Path:
    path = d / "plybook.json"
    doc = {
        "format": "plyteam.plybook/1",
        "units": "mm",
        "cell": "cell.json",
        "tool": {
            "shape": {
                "type": "half_cylinder",
                "radius_mm": 1000.0,
                "length_mm": 4000.0,
                "origin_mm": [0.0, 0.0, 800.0],
            }
        },
        "plies": [rect_ply("A", 1, 500, -200, 700, 300)],
    }
    path.write_text(json.dumps(doc))
    return path


def huge_outline(d: Path) -> Path:
    ply = rect_ply("A", 1, 500, -200, 1, 1)
    ply["outline"] = [[0, 0], [1e7, 0], [1e7, 1e7], [0, 1e7]]
    return write_book(d, [ply])


def units_m(d: Path) -> Path:
    path = many_plies(d)
    doc = json.loads(path.read_text())
    doc["units"] = "m"
    path.write_text(json.dumps(doc))
    return path


CASES = {
    "500 outline plies x 600 vertices (~400,000 in all, near the cap)": many_plies,
    "one mesh ply of 186,000 vertices (25 MB OBJ)": dense_mesh,
    "outline circle of 10,000 points": dense_circle,
    "zig-zag outline of 5,000 teeth": zigzag,
    "9 MB plybook JSON (380,000 junk entries)": ten_mb_json,
    "8 MB of nesting brackets": deep_nesting,
    "cell.json a symlink to /dev/zero": dev_zero_cell,
    "outline 1e7 mm across": huge_outline,
    "`units: m` on the 500-ply mm plybook": units_m,
}


def run_case(path: Path, out: Path) -> tuple[int, float, float, str]:
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "plyteam.core", "analyze", str(path), "--out", str(out), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT.parent,
    )
    err = proc.stderr.read() if proc.stderr else ""
    _pid, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    first = next((ln for ln in err.splitlines() if "error:" in ln), "")
    return proc.returncode, wall, usage.ru_maxrss / 1024, first.split("error: ", 1)[-1]


def main() -> None:
    rows = []
    with tempfile.TemporaryDirectory(prefix="plyteam-bounds-") as tmp:
        for k, (name, make) in enumerate(CASES.items()):
            d = Path(tmp) / f"c{k}"
            path = make(d)
            size = path.stat().st_size / 1e6
            code, wall, mb, msg = run_case(path, d / "analysis.json")
            msg = msg.replace(str(d), "…")
            short = msg if len(msg) < 90 else msg[:87] + "..."
            rows.append(f"| {name} | {size:.1f} | {code} | {wall:.1f} | {mb:.0f} | {short or 'analysed'} |")
            print(rows[-1], flush=True)
    md = [
        "## Bounds (`benchmarks/bench_bounds.py`)",
        "",
        f"{machine()}; one `plyteam analyze` process per case (start-up and imports included), peak RSS "
        "from `wait4`. Target: every input of at most 10 MB answered in at most 30 s and 2 GB.",
        "",
        "| case | manifest MB | exit | wall s | peak MB | outcome |",
        "|---|---|---|---|---|---|",
        *rows,
    ]
    update_section("bounds", "\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
