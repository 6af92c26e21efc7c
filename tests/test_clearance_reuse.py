"""The clearance check's shortcuts against what they replace: the tool's per-group distance equals the
brute-force least over every triangle, and the verify loop's plybook/cell reuse reloads a changed file."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from plyteam.core.checks.clearance.geometry import Boxes, box_triangle
from plyteam.core.checks.clearance.sweep import SKIP_M, Fixed, Mesh, _Pair
from plyteam.core.motion.layout import read_cell, reused_sources

ROOT = Path(__file__).resolve().parent.parent


def _plate(n: int) -> np.ndarray:
    """(2 n², 3, 3) a wavy 2 m x 1 m plate, two triangles per grid cell."""
    x, y = np.meshgrid(np.linspace(0, 2, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    z = 0.1 * np.sin(3 * x) * np.cos(2 * y)
    p = np.stack([x, y, z], axis=-1)
    a, b, c, d = p[:-1, :-1], p[1:, :-1], p[1:, 1:], p[:-1, 1:]
    return np.concatenate(
        [np.stack([a, b, c], -2).reshape(-1, 3, 3), np.stack([a, c, d], -2).reshape(-1, 3, 3)]
    )


def test_a_box_to_tool_group_distance_is_the_brute_force_least_over_its_triangles():
    tri = _plate(24)
    mesh = Mesh.of(tri, 0.25)
    rng = np.random.default_rng(7)
    k = 60
    frames = np.tile(np.eye(4), (k, 1, 1))
    for n in range(k):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        frames[n, :3, :3] = q
    frames[:, :3, 3] = rng.uniform([-0.2, -0.2, -0.1], [2.2, 1.2, 0.4], size=(k, 3))
    half = rng.uniform(0.02, 0.3, size=(k, 3))
    boxes = Boxes.of(-half, half, frames)
    groups = rng.integers(0, len(mesh.members), size=k)
    got = _Pair(Fixed(None, ("",)), mesh)._to_mesh(boxes, groups)
    for n, g in enumerate(groups):
        m = mesh.members[g]
        want = box_triangle(boxes.take(np.full(len(m), n)), tri[m]).min()
        assert abs(got[n] - want) <= SKIP_M, (n, got[n], want)
    assert (got == 0).any() and (got > 0.05).any()  # touching and clear boxes both seen


def test_the_verify_loop_reads_a_cell_once_and_again_when_it_changes(tmp_path):
    cell = tmp_path / "cell.json"
    doc = json.loads((ROOT / "samples" / "semicylinder" / "cell.json").read_text(encoding="utf-8"))
    cell.write_text(json.dumps(doc), encoding="utf-8")
    assert read_cell(cell) is not read_cell(cell)  # outside the loop: read every time
    with reused_sources():
        first = read_cell(cell)
        assert read_cell(str(cell)) is first
        doc["safety_distance_mm"] = float(first.safety_distance_mm) + 123.0
        cell.write_text(json.dumps(doc, indent=2), encoding="utf-8")
        os.utime(cell, ns=(1, 1))
        again = read_cell(cell)
        assert again is not first
        assert float(again.safety_distance_mm) == float(first.safety_distance_mm) + 123.0
    assert read_cell(cell) is not again
