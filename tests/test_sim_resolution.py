"""``ply_resolution_mm`` remeshes each flat pattern; the drape and the UVs are carried over (no bpy)."""

from __future__ import annotations

import numpy as np
import pytest
from plyteam.core.motion.cloth import mean_edge
from sim_plans import make_plan


@pytest.mark.slow
def test_every_ply_is_remeshed_at_the_resolution_whatever_its_input_mesh(tmp_path):
    from plyteam.core.motion.layout import load_layout

    make_plan(tmp_path / "plan.json", ["P01", "P07", "P13"], ["R1", "R2"])  # mesh, outline+mapping, dry NCF
    for res in (20.0, 40.0):
        layout = load_layout(tmp_path / "plan.json", None, res)
        for ply in layout.plies:
            assert abs(mean_edge(ply.flat, ply.faces) * 1000 / res - 1) < 0.2, (ply.id, res)
            assert ply.uv.shape == (len(ply.flat), 2)
            # flat pattern (table) and drape are the same developable sheet: edge lengths agree
            e = np.vstack([ply.faces[:, [0, 1]], ply.faces[:, [1, 2]]])
            flat = np.linalg.norm(ply.flat[e[:, 0]] - ply.flat[e[:, 1]], axis=1)
            draped = np.linalg.norm(ply.target[e[:, 0]] - ply.target[e[:, 1]], axis=1)
            assert np.median(np.abs(draped / flat - 1)) < 0.02, ply.id
    coarse = load_layout(tmp_path / "plan.json", None, 40.0).ply("P01")
    fine = load_layout(tmp_path / "plan.json", None, 20.0).ply("P01")
    assert 3.0 < len(fine.flat) / len(coarse.flat) < 5.0  # vertices ∝ area / resolution², not the input's
