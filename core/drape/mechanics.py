"""Heavy elastica: the large-deflection shape of an inextensible strip bending under its own weight.

The reference the cloth simulation is validated against, solved independently of Blender as a
boundary-value problem (``scipy.integrate.solve_bvp``). A strip of bending rigidity ``B`` (N·m, per unit
width) and weight ``w`` (N/m², per unit area) bends only through ``B/w = c³``, the cube of its *bending
length* ``c`` (Peirce 1930; ASTM D1388 measures it with the cantilever test), so every function here takes
``c`` and lengths in metres.

Arc length ``s`` runs along the strip, ``θ(s)`` is the tangent's angle above the horizontal, ``x, y``
the position (y up). With ``n = (H, V)`` the force the part beyond ``s`` exerts on the part before it,
moment balance gives ``c³ θ'' = (H sin θ − V cos θ)/w`` and ``V' = w``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G = 9.80665  # m/s²


def bending_length_m(rigidity_nm: float, areal_weight_gsm: float) -> float:
    """Peirce's bending length ``c = (B / W)^(1/3)`` from the flexural rigidity per width (N·m) and gsm."""
    return float((rigidity_nm / (areal_weight_gsm * 1e-3 * G)) ** (1.0 / 3.0))


def flexural_rigidity_nm(bending_length: float, areal_weight_gsm: float) -> float:
    """``B = W c³`` (N·m per unit width) from the bending length (m) and the areal weight."""
    return float(areal_weight_gsm * 1e-3 * G * bending_length**3)


@dataclass(frozen=True)
class Shape:
    """A solved strip: samples along its arc length (m) of angle, x and y."""

    s: np.ndarray
    theta: np.ndarray
    x: np.ndarray
    y: np.ndarray


def cantilever(length: float, c: float, n: int = 201) -> Shape:
    """A strip clamped horizontally at ``s = 0`` and free at ``s = length`` (V(L) = 0, no moment there).

    ``c³ θ'' = (L − s) cos θ``, ``θ(0) = 0``, ``θ'(L) = 0``. Continuation in the load (small c⁻³ first)
    keeps the Newton iteration on the physical branch for long, floppy strips.
    """
    s = np.linspace(0.0, length, n)
    guess = np.zeros((4, n))  # θ, θ', x, y
    guess[2] = s
    shape = None
    for k in np.geomspace(min(1.0, (length / c) ** -3 * 0.1), 1.0, 12):
        a = k / c**3

        def f(t, u, a=a):
            th, dth, _x, _y = u
            return np.vstack([dth, a * (length - t) * np.cos(th), np.cos(th), np.sin(th)])

        def bc(u0, u1):
            return np.array([u0[0], u1[1], u0[2], u0[3]])

        from scipy.integrate import solve_bvp  # here: scipy.integrate costs 0.15 s to import

        sol = solve_bvp(f, bc, s, guess, tol=1e-6, max_nodes=20000)
        if not sol.success:
            raise RuntimeError(f"cantilever elastica did not converge: {sol.message}")
        guess = sol.sol(s)
        shape = Shape(s, guess[0], guess[2], guess[3])
    assert shape is not None
    return shape


def cantilever_tip_drop(length: float, c: float) -> float:
    """Vertical drop (m, positive down) of the free end of a clamped horizontal cantilever."""
    return float(-cantilever(length, c).y[-1])


def held_loop(length: float, chord: float, c: float, n: int = 201) -> Shape:
    """A strip of arc length ``length`` clamped horizontally at both ends, ``chord`` apart, same height.

    What two vacuum pads do when they hold a ply flat but closer than its flat distance: the span between
    them sags as a loop. Solved on the half span by symmetry (``θ = 0`` and ``V = 0`` at mid-span), with
    the unknown horizontal force ``H`` as the problem's parameter. Returns the half span, clamp to middle.
    """
    if not 0 < chord <= length:
        raise ValueError("the chord must be positive and at most the strip's length")
    half = length / 2
    s = np.linspace(0.0, half, n)
    amp = 2.0 * np.sqrt(max(1.0 - chord / length, 1e-6))
    th = -amp * np.sin(2 * np.pi * s / length)
    guess = np.vstack(
        [th, np.gradient(th, s), np.cumsum(np.cos(th)) * (s[1] - s[0]), np.cumsum(np.sin(th)) * (s[1] - s[0])]
    )
    a = 1.0 / c**3
    p = np.array([-((2 * np.pi / length) ** 2) * c**3])  # k·H/w of the clamped Euler loop (bending alone)
    sol = None
    for k in np.geomspace(1e-3, 1.0, 10):

        def f(t, u, h, ak=a * k):
            th_, dth, _x, _y = u
            # V(s) = -w (half - s) (upward shear of the middle carried back to the clamp), H = h·w
            return np.vstack(
                [dth, ak * (h[0] * np.sin(th_) + (half - t) * np.cos(th_)), np.cos(th_), np.sin(th_)]
            )

        def bc(u0, u1, h):
            return np.array([u0[0], u0[2], u0[3], u1[0], u1[2] - chord / 2])

        from scipy.integrate import solve_bvp  # here: scipy.integrate costs 0.15 s to import

        sol = solve_bvp(f, bc, s, guess, p=p / k, tol=1e-6, max_nodes=20000)
        if not sol.success:
            raise RuntimeError(f"held-loop elastica did not converge: {sol.message}")
        guess, p = sol.sol(s), sol.p * k
    assert sol is not None
    return Shape(s, guess[0], guess[2], guess[3])


def held_loop_sag(length: float, chord: float, c: float) -> float:
    """Mid-span sag (m, positive down) of a strip held flat at both ends ``chord`` apart."""
    return float(-held_loop(length, chord, c).y.min())


__all__ = [
    "G",
    "Shape",
    "bending_length_m",
    "flexural_rigidity_nm",
    "cantilever",
    "cantilever_tip_drop",
    "held_loop",
    "held_loop_sag",
]
