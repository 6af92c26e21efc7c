"""Regenerate the CAD-only sample: ``.venv/bin/python samples/generate_wingskin.py`` (samples/wingskin).

A doubly curved wing-skin mould given only as a STEP surface (one bicubic B-spline face, 2400 x 1200
mm, crowned 255 mm across and 67 mm along), six plies given only as DXF flat patterns (rounded
rectangles with arc bulges, an obround of lines and arcs, an L, a closed spline with a circular
cut-out) plus a seed point and a fibre direction each. plyteam drapes them (``"drape"`` plies) and
lifts them by the stack below; nothing else describes the part. The mould is written in the
designer's frame (span along +Y, Z up, datum 200 mm before the root), so the plybook's ``transform``
brings it into the cell.
"""

from __future__ import annotations

import json
from pathlib import Path

import ezdxf
import numpy as np
from plyteam.core.synthetic.books import cell_document
from plyteam.core.synthetic.stepwrite import bspline_point, write_step

ROOT = Path(__file__).resolve().parent / "wingskin"
FABRIC = {
    "name": "T300 5HS fabric prepreg",
    "air_permeable": False,
    "areal_weight_gsm": 370,
    "class": "satin",
}
PREPREG = {"name": "UD T700/M21 prepreg", "air_permeable": False, "areal_weight_gsm": 268, "class": "ud"}
#: designer frame -> world: the file's +Y (span) is the tool axis (+X), Z stays up, datum 200 mm on
TRANSFORM = {"tool_axis": "+Y", "up": "+Z", "translation_mm": [200.0, 0.0, 0.0]}


def control_net() -> np.ndarray:
    """World control net: x 200..2600 along the span, y -600..600 across, crown z 1055 mm."""
    xs, ys = np.linspace(200, 2600, 4), np.linspace(-600, 600, 4)
    zx, zy = np.array([0.0, 90.0, 90.0, 0.0]), np.array([0.0, 250.0, 250.0, 0.0])
    return np.array([[[x, y, 800.0 + zx[i] + zy[j]] for j, y in enumerate(ys)] for i, x in enumerate(xs)])


def to_file(p: np.ndarray) -> np.ndarray:
    """World -> designer frame (inverse of TRANSFORM): file = R^T (world - t), R rows [+Y, -X, +Z]."""
    q = np.asarray(p, float) - TRANSFORM["translation_mm"]
    return np.stack([-q[..., 1], q[..., 0], q[..., 2]], axis=-1)


def surface_point(x: float, y: float) -> np.ndarray:
    """World point of the mould above (x, y), by Newton on the Bezier parameters."""
    c = control_net()
    s, t = (x - 200) / 2400, (y + 600) / 1200
    for _ in range(20):
        p = bspline_point(c, s, t)
        ds = (bspline_point(c, s + 1e-6, t) - p)[:2] / 1e-6
        dt = (bspline_point(c, s, t + 1e-6) - p)[:2] / 1e-6
        step = np.linalg.solve(np.column_stack([ds, dt]), np.array([x, y]) - p[:2])
        s, t = s + step[0], t + step[1]
    return bspline_point(c, s, t)


def _save(doc, path: Path) -> None:
    """Write the DXF without its creation time stamps and random GUIDs, so regenerating is a no-op."""
    import io
    import re

    buf = io.StringIO()
    doc.write(buf)
    text = re.sub(r"(?m)^24\d{5}\.\d+$", "2461041.5", buf.getvalue())
    text = re.sub(
        r"\{[0-9A-F]{8}-[0-9A-F]{4}-[0-9A-F]{4}-[0-9A-F]{4}-[0-9A-F]{12}\}",
        "{00000000-0000-4000-8000-000000000000}",
        text,
    )
    text = re.sub(r"(\d+\.\d+\.\d+) @ \S+", r"\1 @ 2026-01-01T00:00:00+00:00", text)
    path.write_text(text, encoding="utf-8", newline="\r\n")


def _doc(units: int = 4):
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = units
    return doc, doc.modelspace()


def rounded_rect(path: Path, length: float, width: float, r: float) -> None:
    """Closed LWPOLYLINE with 90-degree arc bulges (tan(90/4) = 0.4142) at the corners."""
    doc, msp = _doc()
    b = np.tan(np.radians(90) / 4)
    hl, hw = length / 2, width / 2
    pts = [
        (-hl + r, -hw, 0, 0, 0),
        (hl - r, -hw, 0, 0, b),
        (hl, -hw + r, 0, 0, 0),
        (hl, hw - r, 0, 0, b),
        (hl - r, hw, 0, 0, 0),
        (-hl + r, hw, 0, 0, b),
        (-hl, hw - r, 0, 0, 0),
        (-hl, -hw + r, 0, 0, b),
    ]
    msp.add_lwpolyline(pts, format="xyseb", close=True)
    _save(doc, path)


def obround(path: Path, length: float, width: float) -> None:
    """Two LINEs and two ARCs meeting end to end (a chain, not one closed entity)."""
    doc, msp = _doc()
    r, h = width / 2, length / 2 - width / 2
    msp.add_line((-h, -r), (h, -r))
    msp.add_arc((h, 0), r, -90, 90)
    msp.add_line((h, r), (-h, r))
    msp.add_arc((-h, 0), r, 90, 270)
    _save(doc, path)


def l_shape(path: Path, size: float, arm: float) -> None:
    doc, msp = _doc()
    msp.add_lwpolyline([(0, 0), (size, 0), (size, arm), (arm, arm), (arm, size), (0, size)], close=True)
    _save(doc, path)


def spline_with_hole(path: Path, a: float, b: float, hole_r: float) -> None:
    """A cubic SPLINE through 17 points of an ellipse, ending where it starts, with a CIRCLE cut-out."""
    doc, msp = _doc()
    t = np.linspace(0, 2 * np.pi, 17)
    msp.add_spline([(a * np.cos(u), b * np.sin(u), 0) for u in t])
    msp.add_circle((0, 0), hole_r)
    _save(doc, path)


PLIES = [  # id, material, thickness, dxf writer, world seed (x, y), world warp direction, warp angle in the flat
    ("S1", FABRIC, 0.37, lambda p: rounded_rect(p, 2000, 1000, 50), (1400, 0), (1, 0, 0), 0.0),
    ("D1", PREPREG, 0.26, lambda p: obround(p, 1200, 500), (1000, -150), (1, 0, 0), 0.0),
    ("D2", FABRIC, 0.37, lambda p: rounded_rect(p, 900, 400, 30), (1800, 150), (1, 1, 0), 45.0),
    ("L1", PREPREG, 0.26, lambda p: l_shape(p, 600, 200), (2000, -200), (1, 0, 0), 0.0),
    ("H1", FABRIC, 0.37, lambda p: spline_with_hole(p, 250, 180, 60), (700, 250), (1, 0, 0), 0.0),
    ("S2", FABRIC, 0.37, lambda p: rounded_rect(p, 2000, 1000, 50), (1400, 0), (0, 1, 0), 90.0),
]


def main() -> None:
    (ROOT / "dxf").mkdir(parents=True, exist_ok=True)
    write_step(ROOT / "tool.step", to_file(control_net()), "wingskin mould")
    plies = []
    for seq, (pid, mat, thick, writer, (x, y), direction, angle) in enumerate(PLIES, start=1):
        writer(ROOT / "dxf" / f"{pid}.dxf")
        seed = to_file(surface_point(x, y))
        plies.append(
            {
                "id": pid,
                "sequence": seq,
                "material": mat["name"],
                "thickness_mm": thick,
                "drape": {
                    "seed_mm": [round(float(c), 4) for c in seed],
                    "direction": [
                        float(c) for c in to_file(np.array(direction, float)) - to_file(np.zeros(3))
                    ],
                    "dxf": f"dxf/{pid}.dxf",
                    "warp_angle_deg": angle,
                    "step_mm": 10,
                }
                | ({"seed_uv": [100, 100]} if pid == "L1" else {}),
            }
        )  # the L's corner square
    book = {
        "format": "plyteam.plybook/1",
        "units": "mm",
        "name": "wingskin",
        "description": "CAD-only sample: STEP mould + DXF flat patterns + seed/direction; draped by plyteam.",
        "cell": "cell.json",
        "transform": TRANSFORM,
        "materials": {m["name"]: {k: v for k, v in m.items() if k != "name"} for m in (FABRIC, PREPREG)},
        "tool": {"mesh": "tool.step"},
        "plies": plies,
    }
    (ROOT / "plybook.json").write_text(json.dumps(book, indent=2) + "\n")
    (ROOT / "cell.json").write_text(json.dumps(cell_document(2600.0), indent=2) + "\n")
    print(f"wrote {ROOT}")


if __name__ == "__main__":
    main()
