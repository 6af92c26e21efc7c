"""A draped shape behind the tool's working side is data no lay-up can reach: the analysis says so."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from plyteam.core.drape.fit import ToolFit, target_fit
from plyteam.core.geometry.surface import orient_outward

R = 1000.0  # mm


def half_cylinder_sheet(n_theta: int = 60, n_x: int = 20, length: float = 2000.0):
    """An open half-cylinder sheet (a mould laid up from above), axis along X, crown at z = R."""
    th = np.linspace(0.0, np.pi, n_theta + 1)
    xs = np.linspace(0.0, length, n_x + 1)
    v = np.array([(x, R * np.cos(t), R * np.sin(t)) for x in xs for t in th])
    f = []
    for i in range(n_x):
        for j in range(n_theta):
            a, b = i * (n_theta + 1) + j, (i + 1) * (n_theta + 1) + j
            f += [(a, b, a + 1), (a + 1, b, b + 1)]
    return orient_outward(v, np.array(f))


def on_radius(r: np.ndarray, theta: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.column_stack([x, r * np.cos(theta), r * np.sin(theta)])


def test_depth_behind_a_cylinder_is_the_radial_distance_and_nothing_outside_or_over_the_rim():
    tool = ToolFit.of(*half_cylinder_sheet())
    rng = np.random.default_rng(3)
    theta, x = rng.uniform(0.3, np.pi - 0.3, 200), rng.uniform(200, 1800, 200)
    depth_in = rng.uniform(3.0, 20.0, 200)
    inside = tool.depth_behind(on_radius(R - depth_in, theta, x))
    # analytic: the radial distance, less the facets' chord error (R(1 - cos(π/120)) = 0.34 mm)
    assert np.abs(inside - depth_in).max() < 0.4
    outside = tool.depth_behind(on_radius(R + depth_in, theta, x))
    assert outside.max() == 0.0
    # hanging below the open rim (θ = 0: the sheet ends at z = 0 on y = R), under the tool's plane there
    hanging = np.column_stack([x, np.full(200, R - 1.0), -depth_in])
    assert tool.depth_behind(hanging).max() == 0.0


def test_target_fit_counts_vertices_past_the_limit():
    tool = ToolFit.of(*half_cylinder_sheet())
    theta = np.linspace(0.5, 2.5, 50)
    depth = np.r_[np.zeros(40), np.full(10, 6.0)]  # 10 of 50 vertices 6 mm behind the working side
    fit = target_fit(tool, on_radius(R - depth, theta, np.full(50, 1000.0)), limit_mm=2.0)
    assert fit.behind == 10 and fit.vertices == 50 and not fit.fits
    assert fit.max_mm == pytest.approx(6.0, abs=0.4)
    assert target_fit(tool, on_radius(np.full(50, R + 0.5), theta, np.full(50, 1000.0)), 2.0).fits


@pytest.mark.slow
def test_plyteam_analyze_warns_of_a_ply_sunk_into_the_tool(tmp_path: Path):
    # the semicylinder sample with one ply's drape moved 8 mm towards the axis (into the mould)
    book = tmp_path / "semicylinder"
    shutil.copytree(Path(__file__).resolve().parents[1] / "samples" / "semicylinder", book)
    mesh = book / "meshes" / "P10.obj"
    lines = []
    for line in mesh.read_text().splitlines():
        if line.startswith("v "):
            x, y, z = (float(c) for c in line.split()[1:4])
            s = 1.0 - 8.0 / np.hypot(y, z)
            line = f"v {x} {y * s} {z * s}"
        lines.append(line)
    mesh.write_text("\n".join(lines) + "\n")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.core",
            "analyze",
            str(book / "plybook.json"),
            "--quiet",
            "--out",
            str(tmp_path / "analysis.json"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    warned = [ln for ln in (out.stdout + out.stderr).splitlines() if "behind the tool" in ln]
    assert len(warned) == 1 and "ply P10:" in warned[0], warned
    doc = json.loads((tmp_path / "analysis.json").read_text())
    fits = {p["id"]: p["target_behind_tool"] for p in doc["plies"]}
    assert fits["P10"]["max_behind_mm"] == pytest.approx(8.0, abs=1.0)
    assert fits["P10"]["vertices_behind"] > 0.9 * fits["P10"]["vertices"]
    assert all(f["vertices_behind"] == 0 for k, f in fits.items() if k != "P10")
