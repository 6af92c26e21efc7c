"""A minimal AP214 STEP writer for one B-spline surface face (the tool of CAD-only samples and tests).

OpenCASCADE (cascadio) reads STEP but cannot write it; a single untrimmed bicubic face is all a sample
mould needs, so the few entities are written here: the face bounded by its four boundary curves in a
shell-based surface model, lengths in mm.
"""

from __future__ import annotations

import os

import numpy as np

from ..base.atomic import write_text


def _bezier_knots(n: int, degree: int) -> tuple[list[int], list[float]]:
    """Clamped uniform knot vector (multiplicities, values) for ``n`` control points."""
    spans = n - degree
    mult = [degree + 1] + [1] * (spans - 1) + [degree + 1]
    return mult, [float(k) for k in range(spans + 1)]


def bspline_surface_step(control: np.ndarray, name: str = "tool", degree: int = 3) -> str:
    """STEP text of the untrimmed B-spline surface with control net ``control`` (nu, nv, 3) in mm."""
    nu, nv, _ = control.shape
    lines: list[str] = []

    def add(text: str) -> int:
        lines.append(text)
        return len(lines)

    def pt(p: np.ndarray) -> int:
        return add(f"CARTESIAN_POINT('',({p[0]:.6f},{p[1]:.6f},{p[2]:.6f}))")

    ctx = add("APPLICATION_CONTEXT('automotive design')")
    add(f"APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,#{ctx})")
    pctx = add(f"PRODUCT_CONTEXT('',#{ctx},'mechanical')")
    prod = add(f"PRODUCT('{name}','{name}','',(#{pctx}))")
    form = add(f"PRODUCT_DEFINITION_FORMATION('','',#{prod})")
    dctx = add(f"PRODUCT_DEFINITION_CONTEXT('part definition',#{ctx},'design')")
    pdef = add(f"PRODUCT_DEFINITION('design','',#{form},#{dctx})")
    pds = add(f"PRODUCT_DEFINITION_SHAPE('','',#{pdef})")
    mm = add("(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT(.MILLI.,.METRE.))")
    rad = add("(NAMED_UNIT(*)PLANE_ANGLE_UNIT()SI_UNIT($,.RADIAN.))")
    sr = add("(NAMED_UNIT(*)SI_UNIT($,.STERADIAN.)SOLID_ANGLE_UNIT())")
    unc = add(f"UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-03),#{mm},'distance_accuracy_value','')")
    gctx = add(
        f"(GEOMETRIC_REPRESENTATION_CONTEXT(3)GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#{unc}))"
        f"GLOBAL_UNIT_ASSIGNED_CONTEXT((#{mm},#{rad},#{sr}))REPRESENTATION_CONTEXT('',''))"
    )
    o = pt(np.zeros(3))
    dz = add("DIRECTION('',(0.,0.,1.))")
    dx = add("DIRECTION('',(1.,0.,0.))")
    ax = add(f"AXIS2_PLACEMENT_3D('',#{o},#{dz},#{dx})")
    ids = [[pt(control[i, j]) for j in range(nv)] for i in range(nu)]
    mu, ku = _bezier_knots(nu, degree)
    mv, kv = _bezier_knots(nv, degree)
    fmt = lambda xs: ",".join(str(x) if isinstance(x, int) else f"{x:.1f}" for x in xs)  # noqa: E731
    rows = ",".join("(" + ",".join(f"#{k}" for k in row) + ")" for row in ids)
    surf = add(
        f"B_SPLINE_SURFACE_WITH_KNOTS('',{degree},{degree},({rows}),.UNSPECIFIED.,.F.,.F.,.F.,"
        f"({fmt(mu)}),({fmt(mv)}),({fmt(ku)}),({fmt(kv)}),.UNSPECIFIED.)"
    )
    corners = [ids[0][0], ids[-1][0], ids[-1][-1], ids[0][-1]]
    verts = [add(f"VERTEX_POINT('',#{c})") for c in corners]
    borders = [
        [ids[i][0] for i in range(nu)],
        [ids[-1][j] for j in range(nv)],
        [ids[i][-1] for i in range(nu)][::-1],
        [ids[0][j] for j in range(nv)][::-1],
    ]
    oriented = []
    for k, cps in enumerate(borders):
        mk, kk = _bezier_knots(len(cps), degree)
        curve = add(
            f"B_SPLINE_CURVE_WITH_KNOTS('',{degree},({','.join(f'#{c}' for c in cps)}),.UNSPECIFIED.,.F.,"
            f".F.,({fmt(mk)}),({fmt(kk)}),.UNSPECIFIED.)"
        )
        edge = add(f"EDGE_CURVE('',#{verts[k]},#{verts[(k + 1) % 4]},#{curve},.T.)")
        oriented.append(add(f"ORIENTED_EDGE('',*,*,#{edge},.T.)"))
    loop = add(f"EDGE_LOOP('',({','.join(f'#{e}' for e in oriented)}))")
    bound = add(f"FACE_OUTER_BOUND('',#{loop},.T.)")
    face = add(f"ADVANCED_FACE('',(#{bound}),#{surf},.T.)")
    shell = add(f"OPEN_SHELL('',(#{face}))")
    model = add(f"SHELL_BASED_SURFACE_MODEL('',(#{shell}))")
    rep = add(f"MANIFOLD_SURFACE_SHAPE_REPRESENTATION('{name}',(#{ax},#{model}),#{gctx})")
    add(f"SHAPE_DEFINITION_REPRESENTATION(#{pds},#{rep})")
    head = [
        "ISO-10303-21;",
        "HEADER;",
        f"FILE_DESCRIPTION(('{name}: one B-spline surface face'),'2;1');",
        f"FILE_NAME('{name}.step','2026-01-01T00:00:00',('plyteam'),(''),'plyteam core.stepwrite','','');",
        "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));",
        "ENDSEC;",
        "DATA;",
    ]
    body = [f"#{k}={text};" for k, text in enumerate(lines, start=1)]
    return "\n".join(head + body + ["ENDSEC;", "END-ISO-10303-21;"]) + "\n"


def write_step(path: str | os.PathLike[str], control: np.ndarray, name: str = "tool") -> None:
    write_text(path, bspline_surface_step(np.asarray(control, float), name))


def bspline_point(control: np.ndarray, s: float, t: float) -> np.ndarray:
    """Point of the single-span bicubic (Bezier) surface at (s, t) in [0, 1]^2."""

    def bern(x: float) -> np.ndarray:
        return np.array([(1 - x) ** 3, 3 * x * (1 - x) ** 2, 3 * x * x * (1 - x), x**3])

    return np.einsum("i,j,ijk->k", bern(s), bern(t), control)
