"""Blender cloth from physical material properties, in process time (calibration: docs/simulation.md).

Blender's cloth solver knows neither the scene's frame rate nor SI rigidities, so both are mapped here,
with constants *measured* against physics (tests/test_sim_mechanics.py and benchmarks/bench_simulation.py):

- time: one frame advances the cloth by ``CLOTH_S_PER_FRAME × time_scale`` seconds whatever the fps
  (free fall, measured on bpy 5.x: 0.0318 s). A video frame spans ``time_scale/fps`` process seconds,
  so the cloth's ``time_scale`` is their ratio, with enough solver steps per frame to keep each step
  at most ``step_s`` of process time;
- mass: Blender's ``mass`` is per vertex: areal weight × ply area / vertex count;
- bending: the hinge springs' stiffness is ``bending / mean edge``, so a mesh of spacing ``h`` has a
  rigidity per width ∝ bending / h and a bending length ``c³ = K_BEND · bending · h / m_vertex``;
  ``K_BEND`` is fitted once to the heavy-elastica cantilever (core/drape/mechanics.py);
- stretch: carbon fibre is practically inextensible in tension. At solver steps of 5 ms or less the
  tension springs are 10× stiffer than compression (a taut 1 m span held at its flat distance
  stretches 0.02 % and sags 8 mm; at the default 20 ms, tension = compression: 0.10 % and 18 mm).
  Compression stays soft: a thin ply buckles rather than shortens, and stiff compression springs lock
  the irregular triangle mesh against bending (tension and compression both ×10: a c = 30 mm
  cantilever 43 % too stiff). The stiff tension needs the 5 ms step: at 10–20 ms the cantilever
  wanders 10–25 % with the settle time (the implicit solver's conjugate gradients stop short on the
  stiffer system), and 4× the steps cost 4× the bake; shear from the material's relative shear
  stiffness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CLOTH_S_PER_FRAME = 0.0318  # cloth seconds per frame at cloth time_scale 1 (free fall, any fps)
MASS_SCALE = 1000.0  # Blender mass = kg × this (grams): every force below scales with it, so the physics
# is unchanged, while Blender's solver keeps its tolerances (vertex masses of 0.02 g misbehave)
K_BEND = 1.0e-5  # c³ = K_BEND · bending · h / m_vertex (m³, m_vertex scaled), fitted to the cantilever
COMPRESSION = 84.0  # compression = COMPRESSION · m_vertex / h: stiffer locks the mesh against bending
STRETCH = 84.0  # tension = STRETCH · m_vertex / h at the 20 ms step: a taut 1 m span stretches 0.10 %
STRETCH_FIBRE = 840.0  # tension at steps <= FIBRE_STEP_S: the same span stretches 0.02 %
FIBRE_STEP_S = 0.005  # the fibre-stiff tension's statics need this step (wander 10-25 % at 10-20 ms)
SHEAR_MAX = 0.1  # shear stiffness of relative shear 1, as a fraction of the compression stiffness
DAMPING = 5.0 / 0.3  # spring damping per (scaled) kg of vertex mass: Blender's default ratio, 5 for 0.3
AIR_DRAG = 0.5  # 1/s: linear air drag rate on a ply moving through still air
STEP_S = 0.02  # default longest process time per solver step (cantilever statics within 1 % of 2 ms)


@dataclass(frozen=True)
class ClothParams:
    """The Blender cloth numbers of one ply, and the physics they stand for (for the report)."""

    mass_per_vertex_kg: float  # physical; Blender gets it × MASS_SCALE
    bending: float
    shear: float
    stretch: float
    compression: float
    damping: float
    air: float
    time_scale: float
    quality: int
    bending_length_mm: float
    mean_edge_mm: float


def mean_edge(vertices: np.ndarray, faces: np.ndarray) -> float:
    e = np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return float(np.mean(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)))


def area(vertices: np.ndarray, faces: np.ndarray) -> float:
    t = vertices[faces]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def cloth_params(
    vertices: np.ndarray,
    faces: np.ndarray,
    areal_weight_gsm: float,
    bending_length_mm: float,
    shear: float,
    process_s_per_frame: float,
    step_s: float = STEP_S,
    air_drag: float = AIR_DRAG,
) -> ClothParams:
    """Blender cloth settings for a flat mesh (m) of a material, simulated in process time."""
    h = mean_edge(vertices, faces)
    m_phys = areal_weight_gsm * 1e-3 * area(vertices, faces) / len(vertices)
    m_v = m_phys * MASS_SCALE
    c = bending_length_mm * 1e-3
    bending = c**3 * m_v / (K_BEND * h)
    ts = process_s_per_frame / CLOTH_S_PER_FRAME
    quality = max(2, math.ceil(process_s_per_frame / step_s))
    stretch = (STRETCH_FIBRE if step_s <= FIBRE_STEP_S + 1e-12 else STRETCH) * m_v / h
    compression = COMPRESSION * m_v / h
    return ClothParams(
        m_phys,
        bending,
        SHEAR_MAX * shear * compression,
        stretch,
        compression,
        DAMPING * m_v,
        air_drag * m_v,
        ts,
        quality,
        bending_length_mm,
        h * 1000,
    )


def apply(settings, p: ClothParams) -> None:
    """Write ``p`` into a ``ClothSettings`` (bpy)."""
    settings.quality = p.quality
    settings.time_scale = p.time_scale
    settings.mass = p.mass_per_vertex_kg * MASS_SCALE
    settings.bending_model = "ANGULAR"
    settings.bending_stiffness = p.bending
    settings.tension_stiffness = p.stretch
    settings.compression_stiffness = p.compression
    settings.shear_stiffness = p.shear
    # damping forces do not scale with mass in Blender: per-kg damping keeps light plies from falling
    # as through syrup (with the default 5 a 0.4 g vertex falls at 0.6 m/s terminal speed)
    for k in ("tension_damping", "compression_damping", "shear_damping", "bending_damping"):
        setattr(settings, k, p.damping)
    settings.air_damping = p.air


__all__ = ["CLOTH_S_PER_FRAME", "K_BEND", "ClothParams", "cloth_params", "apply", "mean_edge", "area"]
