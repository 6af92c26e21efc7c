"""``plyteam analyze``: ply properties, gripper options and the dependency matrix of a plybook."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ...analysis import cellfit
from ...analysis.analyze import Analysis, FeasibilityError, analyze
from ...analysis.table_turn import TurnSource
from ...base.atomic import write_json
from ...base.errors import InputError
from ...inputs.cell import load_cell, parse_cell
from ...inputs.plybook import load_plybook, read_json
from . import COMMANDS

HELP = COMMANDS["analyze"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plybook", type=Path, help="plybook manifest (JSON)")
    p.add_argument("--cell", type=Path, default=None, help="cell file (default: the plybook's own)")
    p.add_argument(
        "--out", type=Path, default=Path("analysis.json"), help="output JSON (default analysis.json)"
    )
    p.add_argument("--plots", type=Path, default=None, metavar="DIR", help="write PNG figures into DIR")
    p.add_argument("--quiet", action="store_true", help="no table, only the summary line")
    p.add_argument(
        "--suggest-cell",
        action="store_true",
        help="print the smallest cell changes (cell.json keys, old -> new) that fix the reach/fit refusals; "
        "writes no analysis",
    )
    p.add_argument(
        "--out-cell",
        type=Path,
        default=None,
        metavar="FILE",
        help="with --suggest-cell: write the cell with the changes made to FILE",
    )
    p.add_argument(
        "--keep-going",
        action="store_true",
        help="leave out plies without a gripper option (listed) and analyse the rest",
    )


def _option_text(o) -> str:
    return f"{'+'.join(o.robots)} {o.kind}" + ("" if o.gripper_type == "snake" else f" ({o.gripper_type})")


def _options_text(pa) -> str:
    return ", ".join(_option_text(o) for o in pa.gripper_options)


def _sag_text(pa) -> str:
    """The least predicted carried sag of the ply's options (mm), ``!`` when even that is past the limit."""
    sags = [o.predicted_sag_mm for o in pa.gripper_options if o.predicted_sag_mm is not None]
    return f"{min(sags):.0f}" + ("!" if pa.every_option_sags else "") if sags else "-"


def sag_notes(analysis: Analysis) -> list[str]:
    """One line per ply whose options were dropped or all sag, and per material without a prediction."""
    limit = analysis.cell.acceptance.max_sag_mm
    lines = []
    for p in analysis.plies:
        if p.every_option_sags:
            best = min(o.predicted_sag_mm for o in p.gripper_options)
            lines.append(
                f"warning: ply {p.id}: every option sags past the limit (predicted {best:.0f} mm > "
                f"{limit:g} mm while carried, bending length {p.bending_length_mm:g} mm, "
                f"{p.bending_length_source}): kept, expect the simulation to flag it"
            )
        if p.sag_dropped:
            what = ", ".join(f"{_option_text(o)} {o.predicted_sag_mm:.0f} mm" for o in p.sag_dropped)
            lines.append(
                f"ply {p.id}: dropped {len(p.sag_dropped)} option(s) predicted to sag past {limit:g} mm: {what}"
            )
    for p in analysis.plies:
        fit = p.target_fit
        if fit is not None and not fit.fits:
            lines.append(
                f"warning: ply {p.id}: {fit.behind} of {fit.vertices} vertices of its draped shape lie more than "
                f"{fit.limit_mm:g} mm behind the tool's working side (up to {fit.max_mm:.1f} mm): no lay-up can "
                "reach them, so its simulated deviation includes them (re-drape it on this tool)"
            )
    for p in analysis.plies:
        if p.table_turn.source is TurnSource.DROP:
            lines.append(
                f"note: ply {p.id} lies on the table turned 180° (its long side runs against the table's along "
                "the rails at the drop): each robot picks the end it lays; set its 'table_turn_deg' to override"
            )
    for p in analysis.plies:
        if p.overhang is not None:
            lines.append(
                f"warning: ply {p.id}: {p.overhang.area_mm2:.0f} mm² ({100 * p.overhang.share:.1f} % of the ply) "
                "of its target overhangs the tool, with no mould under it: the cloth will hang off there "
                "(trim the flat pattern at the tool's edge or support it)"
            )
    for name in dict.fromkeys(p.material.name for p in analysis.plies if p.bending_length_mm is None):
        lines.append(
            f"note: material {name} names no class or bending length: its plies get no sag prediction"
        )
    return lines


def table(analysis: Analysis) -> str:
    levels = analysis.graph.levels()
    preds: dict[str, list[str]] = {p.id: [] for p in analysis.plies}
    for a, b in analysis.dependencies:
        preds[b].append(a)
    draped = any(p.max_shear_deg is not None for p in analysis.plies)  # a shear column for plyteam's drapes
    head = (
        f"{'ply':<5} {'seq':>3} {'area m2':>8} {'rect mm':>12} {'ang':>6} {'curv':<6} {'R mm':>6} {'lvl':>3}  "
        + (f"{'shear':>6}  " if draped else "")
        + f"{'material':<22} {'on top of':<18} {'sag':>4}  options"
    )
    lines = [head, "-" * len(head)]
    for p in analysis.plies:
        r = p.rect
        bend = f"{p.curvature.min_bend_radius_mm:.0f}" if p.curvature.min_bend_radius_mm else "-"
        mat = p.material.name[:21] + ("*" if p.material.air_permeable else "")
        below = ",".join(preds[p.id]) or "-"
        shear = "-" if p.max_shear_deg is None else f"{p.max_shear_deg:.1f}" + ("!" if p.shear_locked else "")
        lines.append(
            f"{p.id:<5} {p.sequence:>3} {p.area_mm2 * 1e-6:>8.3f} {r.length_mm:>5.0f}x{r.width_mm:<6.0f} "
            f"{r.angle_deg:>6.1f} {p.curvature.kind:<6} {bend:>6} {levels[p.id]:>3}  "
            + (f"{shear:>6}  " if draped else "")
            + f"{mat:<22} {below[:18]:<18} {_sag_text(p):>4}  {_options_text(p)}"
        )
    return "\n".join(lines)


#: a cell with real arms: how many rounds of suggest -> apply -> analyse before giving up
MODEL_ROUNDS = 4


def _report(book, cell):
    try:
        return analyze(book, cell, keep_going=True).feasibility
    except FeasibilityError as exc:
        return exc.report


def _round(report) -> tuple[list, list[str]]:
    """Print each refused ply's fix; the merged changes and their conflicts."""
    fixes = []
    for p in report.plies:
        got = p.suggestion()
        fixes += got
        if got:
            print(f"ply {p.ply_id}: " + "; ".join(f.text() for f in got))
        else:
            print(f"ply {p.ply_id}: no change of the cell's dimensions fixes it (see the reasons above)")
    return cellfit.merge(fixes)


def _on_top(changes: list, more: list) -> list:
    """``more`` made on top of ``changes``: a key changed again keeps its original old value."""
    have = {c.label: c for c in changes}
    for c in more:
        have[c.label] = cellfit.CellChange(
            c.path, c.label, have[c.label].old if c.label in have else c.old, c.new, c.way
        )
    return list(have.values())


def _ways_out(report) -> list[list]:
    """Each refused ply's ways out, every one its reasons name (its needed changes with each of its
    alternatives, not only the smallest), smallest first."""
    out: dict[tuple, list] = {}
    for p in report.plies:
        for alt in [f for f in p.alternatives if f.changes] or [None]:
            fixes = list(p.needed) + ([alt] if alt is not None else [])
            if fixes:
                changes = cellfit.merge(fixes)[0]
                out.setdefault(tuple((c.label, str(c.new)) for c in changes), changes)
    return sorted(out.values(), key=lambda cs: sum(c.size_mm for c in cs))


def _verified(book, doc, cell_path: Path, changes: list, report) -> list:
    """A cell with real arms: one arm's smallest change may cost another ply its option (the IK is no
    sphere), and the plies' smallest changes may pull one key two ways. So each round tries, on top of
    the changes kept so far, the refused plies' merged smallest changes and each single way out of each
    refused ply (every alternative their reasons name: a wider bar may serve where moving the rail for
    a team breaks other plies), analysing the cell each gives, and keeps the one that leaves the fewest
    plies refused (then the smallest); until the cell analyses clean, no candidate refuses fewer plies,
    or :data:`MODEL_ROUNDS` are spent (said on the console)."""
    kept: list = []
    for k in range(1, MODEL_ROUNDS + 1):
        refused = (len(report.plies), len(report.cell))
        best = None
        for more in [changes, *_ways_out(report)]:
            trial = _on_top(kept, more)
            got = _report(book, parse_cell(cellfit.apply(doc, trial), f"cell {cell_path}", Path(cell_path)))
            key = (len(got.plies), len(got.cell), sum(c.size_mm for c in trial))
            if best is None or key < best[0]:
                best = (key, trial, got)
            if got.ok:
                break
        assert best is not None
        if best[0][:2] >= refused:
            break
        kept, report = best[1], best[2]
        if report.ok:
            print(f"the suggested cell analyses clean (round {k})")
            return kept
        print(f"round {k}: the best cell found still refuses {len(report.plies)} ply(ies):")
        changes, _conflicts = _round(report)
        if not changes and not _ways_out(report):
            break
    print("the suggested cell does not analyse clean yet: move the layout by hand from here")
    return kept or changes


def suggest_cell(book, cell, cell_path: Path, out_cell: Path | None) -> int:
    """``--suggest-cell``: the refusals, the fix of each ply and the merged cell diff (exit 0)."""
    report = _report(book, cell)
    if report.ok:
        print(f"the cell fits every ply of {book.name}: no change")
        return 0
    print(report.table())
    print()
    changes, conflicts = _round(report)
    if report.cell:
        print("the cell/tool clashes above need the layout moved by hand: no change suggested for them")
    print()
    if not changes:
        print("no cell change suggested")
        return 0
    doc = read_json(cell_path, "cell")
    if any(r.model is not None for r in cell.robots):
        changes = _verified(book, doc, cell_path, changes, report)
    print(f"suggested cell changes ({cell_path}, key: old → new):")
    for c in changes:
        print(f"  {c.label}: {cellfit.show(c.old)} → {cellfit.show(c.new)}")
    for line in conflicts:
        print(f"  conflict: {line}")
    if out_cell is not None:
        write_json(out_cell, cellfit.apply(doc, changes))
        print(f"suggested cell written to {out_cell} (analyse again with --cell {out_cell})")
    return 0


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    book = load_plybook(args.plybook)
    cell_path = args.cell or book.default_cell
    if cell_path is None:
        raise InputError(f"plybook {args.plybook}: no cell file given (--cell) and none beside the plybook")
    cell = load_cell(cell_path)
    if args.out_cell is not None and not args.suggest_cell:
        raise InputError("analyze: --out-cell needs --suggest-cell")
    if args.suggest_cell:
        return suggest_cell(book, cell, Path(cell_path), args.out_cell)
    t1 = time.perf_counter()
    try:
        result = analyze(book, cell, keep_going=args.keep_going)
    except FeasibilityError as exc:
        print(exc.report.table())  # the whole report on stdout; the CLI adds the one-line error on stderr
        raise
    t2 = time.perf_counter()
    doc = result.to_json()
    doc["timing_s"] = {"load": round(t1 - t0, 4), "analysis": round(t2 - t1, 4)}
    write_json(args.out, doc)
    if not args.quiet:
        print(table(result))
        print()
    for name in dict.fromkeys(p.material.name for p in result.plies if p.material.areal_weight_gsm == 0):
        print(f"warning: material {name} has no areal_weight_gsm: its plies weigh 0 g in analysis.json")
    for p in result.plies:
        if p.shear_locked:
            print(
                f"warning: ply {p.id} shears {p.max_shear_deg:.1f} deg, beyond the {p.material.locking_angle_deg:.0f} "
                f"deg locking angle of {p.material.name} ({p.material.drape_class}): it will wrinkle; split it "
                "into darted pieces or move the seed"
            )
    for line in sag_notes(result):
        print(line)
    n_team = sum(all(o.kind == "team" for o in p.gripper_options) for p in result.plies)
    print(
        f"{result.name}: {len(result.plies)} plies ({n_team} need both robots), "
        f"{len(result.dependencies)} dependencies, {len(result.graph.reduction)} in the reduction, "
        f"depth {max(result.graph.levels().values()) + 1}; analysis {t2 - t1:.2f} s (load {t1 - t0:.2f} s)"
    )
    if not result.feasibility.ok:
        print(result.feasibility.table())
        print(f"{len(result.feasibility.plies)} plies left out (--keep-going)")
    print(f"analysis written to {args.out}")
    if args.plots:
        from ...report.plots import write_all

        for path in write_all(result, book, args.plots):
            print(f"plot written to {path}")
    return 0
