"""KUKA KRL (KSS 8.x) per robot: ``<name>.src`` (the motions, outputs and handshakes) and ``<name>.dat``
(every point, the base and tool frames), and the checker every written file passes.

Conventions: ``DEF``/``END`` and ``DEFDAT``/``ENDDAT``; ``$BASE = BASE_CELL`` (the cell's frame in the
robot's $WORLD) and ``$TOOL = TOOL_BAR`` (the gripper bar's middle); PTP targets are ``E6AXIS`` (A1..A6,
E1 the track), LIN targets ``E6POS`` in BASE_CELL; a PTP's speed is ``$VEL_AXIS[1..6]`` and
``$VEL_EXTAX[1]`` (the local ``PLY_VEL``), a LIN's ``$VEL.CP`` and ``$VEL.ORI1``; the handshakes are the
counter on ``$OUT[progress_out]`` (``SIGNAL PROGRESS``) and ``WAIT FOR PEER_<ROBOT> >= n`` on the peer's
counter wired to ``$IN[peer_progress_in]``. Machine data the replay needs and a controller already has
(the model, E1's range, speed, acceleration and direction) are ``;PLYTEAM`` comment lines of the ``.dat``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..base.errors import InputError
from ..robot.model import JOINTS
from .program import TOOL, Dwell, Motion, Move, Output, Program, Publish, WaitPeer

#: the most lines a generated file may have (an assumption: keep a program editable on the pendant)
LINE_BUDGET = 60_000
IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,23}$")  # KRL names: at most 24 characters


def module_name(robot: str) -> str:
    name = "PLY_" + re.sub(r"[^A-Za-z0-9_]", "_", robot).upper()
    return name[:24]


def _f(v: float, nd: int = 4) -> str:
    s = f"{v:.{nd}f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _frame(v) -> str:
    return "{" + ",".join(f"{k} {_f(x)}" for k, x in zip("XYZABC", v, strict=True)) + "}"


def _axis(axes) -> str:
    parts = [f"{j} {_f(a)}" for j, a in zip(JOINTS, axes[:6], strict=True)]
    parts += [f"E1 {_f(axes[6])}"] + [f"E{k} 0" for k in range(2, 7)]
    return "{" + ",".join(parts) + "}"


def _pos(cart, e1: float) -> str:
    parts = [f"{k} {_f(x)}" for k, x in zip("XYZABC", cart, strict=True)]
    parts += [f"E1 {_f(e1)}"] + [f"E{k} 0" for k in range(2, 7)]
    return "{" + ",".join(parts) + "}"


def header(prog: Program, plan_name: str) -> list[str]:
    lines = [f";plyteam export of plan {plan_name!r}: robot {prog.robot} ({prog.model.name})"]
    if prog.warning:
        lines.append(f";WARNING: {prog.warning}")
    return lines


def write_src(prog: Program, plan_name: str) -> str:
    name = module_name(prog.robot)
    io = prog.io
    out = ["&ACCESS RVP", "&REL 1", f"DEF {name}()", *header(prog, plan_name)]
    out.append(f"SIGNAL PROGRESS $OUT[{io.progress_out.first}] TO $OUT[{io.progress_out.last}]")
    for peer, rng in sorted(io.peer_progress_in.items()):
        out.append(f"SIGNAL PEER_{module_name(peer)[4:]} $IN[{rng.first}] TO $IN[{rng.last}]")
    out += [
        "$BASE = BASE_CELL",
        "$TOOL = TOOL_BAR",
        "$APO.CPTP = 0",
        "$APO.CDIS = 0",
        "FOR I = 1 TO 6",
        "  $ACC_AXIS[I] = 100",
        "ENDFOR",
        "$ACC_EXTAX[1] = 100",
        "$ACC.CP = 2.3",
        "$ACC.ORI1 = 100",
        "PROGRESS = 0",
    ]
    for g, n in sorted(io.grippers.items(), key=lambda x: x[1]):
        out.append(f"$OUT[{n}] = FALSE ;{g} off")
    out += ["PLY_VEL(10)", "PTP XHOME"]
    vel = None
    for s in prog.steps:
        if isinstance(s, Move):
            if s.motion is Motion.PTP:
                if vel != ("ptp", s.vel):
                    out.append(f"PLY_VEL({_f(s.vel, 2)})")
                    vel = ("ptp", s.vel)
                out.append(f"PTP X{s.point}")
            else:
                if vel != ("lin", s.vel, s.ori):
                    out += [f"$VEL.CP = {_f(s.vel)}", f"$VEL.ORI1 = {_f(s.ori, 3)}"]
                    vel = ("lin", s.vel, s.ori)
                out.append(f"LIN X{s.point}")
        elif isinstance(s, Dwell):
            out.append(f"WAIT SEC {_f(s.seconds, 3)}")
        elif isinstance(s, Output):
            out.append(
                f"$OUT[{s.number}] = {'TRUE' if s.on else 'FALSE'} ;{s.gripper} {'on' if s.on else 'off'}"
            )
        elif isinstance(s, Publish):
            out.append(f"PROGRESS = {s.count}")
        elif isinstance(s, WaitPeer):
            out.append(f"WAIT FOR PEER_{module_name(s.peer)[4:]} >= {s.count}")
    out += [
        "END",
        "",
        "DEF PLY_VEL(PCT:IN)",
        "DECL REAL PCT",
        "DECL INT K",
        "FOR K = 1 TO 6",
        "  $VEL_AXIS[K] = PCT",
        "ENDFOR",
        "$VEL_EXTAX[1] = PCT",
        "END",
    ]
    return "\n".join(out) + "\n"


def write_dat(prog: Program, plan_name: str) -> str:
    name = module_name(prog.robot)
    t = prog.track
    out = ["&ACCESS RVP", "&REL 1", f"DEFDAT {name}", *header(prog, plan_name)]
    out.append(f";PLYTEAM MODEL {prog.model.name}")
    out.append(f";PLYTEAM E1 {_f(t.min_mm)} {_f(t.max_mm)} {_f(t.speed_mm_s)} {_f(t.accel_mm_s2)}")
    out.append(";PLYTEAM E1DIR " + " ".join(_f(v, 9) for v in prog.e1_dir))
    for peer in sorted(prog.io.peer_progress_in):
        out.append(f";PLYTEAM PEER {module_name(peer)[4:]} {peer}")
    for g, n in sorted(prog.io.grippers.items(), key=lambda x: x[1]):
        out.append(f";PLYTEAM GRIPPER {n} {g}")
    out.append("DECL INT I")
    out.append(f"DECL FRAME BASE_CELL={_frame(prog.base)}")
    out.append(f"DECL FRAME TOOL_BAR={_frame(TOOL)}")
    out.append(f"DECL E6AXIS XHOME={_axis(prog.start)}")
    for p in prog.points:
        if p.cart is None:
            out.append(f"DECL E6AXIS X{p.name}={_axis(p.axes)}")
        else:
            out.append(f"DECL E6AXIS J{p.name}={_axis(p.axes)}")  # the joints the LIN ends at
            out.append(f"DECL E6POS X{p.name}={_pos(p.cart, p.axes[6])}")
    out.append("ENDDAT")
    return "\n".join(out) + "\n"


@dataclass(frozen=True)
class Finding:
    file: str
    line: int
    problem: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.problem}"


_DECL = re.compile(r"^DECL (E6AXIS|E6POS|FRAME|INT|REAL) (\w+)(?:=\{(.*)\})?$")
_MOVE = re.compile(r"^(PTP|LIN) (\w+)$")


def _values(body: str) -> dict[str, float]:
    out = {}
    for part in body.split(","):
        k, v = part.strip().split(" ", 1)
        out[k] = float(v)
    return out


def check(src: str, dat: str, model, track, names: tuple[str, str] = ("src", "dat")) -> list[Finding]:
    """Every problem of a generated pair: unbalanced DEF/END (or DEFDAT/ENDDAT), a point used but not
    declared, a motion before any speed, an axis value outside its range, a file over the line budget."""
    fs, fd = names
    found: list[Finding] = []
    for text, fname, opener, closer in ((src, fs, "DEF ", "END"), (dat, fd, "DEFDAT ", "ENDDAT")):
        lines = text.splitlines()
        if len(lines) > LINE_BUDGET:
            found.append(Finding(fname, len(lines), f"{len(lines)} lines, over the budget of {LINE_BUDGET}"))
        depth = 0
        for i, raw in enumerate(lines, 1):
            s = raw.split(";", 1)[0].strip()
            if s.startswith(opener):
                if depth:
                    found.append(Finding(fname, i, f"{opener.strip()} inside an open {opener.strip()}"))
                depth += 1
            elif s == closer:
                if not depth:
                    found.append(Finding(fname, i, f"{closer} without {opener.strip()}"))
                depth = max(0, depth - 1)
        if depth:
            found.append(Finding(fname, len(lines), f"{opener.strip()} without {closer}"))
    declared: dict[str, tuple[str, dict[str, float]]] = {}
    for i, raw in enumerate(dat.splitlines(), 1):
        s = raw.split(";", 1)[0].strip()
        m = _DECL.match(s)
        if not m:
            continue
        kind, name, body = m.groups()
        if not IDENT.match(name):
            found.append(Finding(fd, i, f"{name} is not a KRL name (at most 24 characters)"))
        vals = _values(body) if body else {}
        declared[name] = (kind, vals)
        if kind in ("E6AXIS", "E6POS"):
            for j in model.joints if kind == "E6AXIS" else ():
                if not j.holds(vals.get(j.name, float("nan")), 1e-3):
                    found.append(
                        Finding(
                            fd, i, f"{name}: {j.name} {vals.get(j.name)} outside {j.min_deg:g}..{j.max_deg:g}"
                        )
                    )
            e1 = vals.get("E1", float("nan"))
            if not track.min_mm - 1e-3 <= e1 <= track.max_mm + 1e-3:
                found.append(Finding(fd, i, f"{name}: E1 {e1} outside {track.min_mm:g}..{track.max_mm:g} mm"))
    speed = {"PTP": False, "LIN": False}
    for i, raw in enumerate(src.splitlines(), 1):
        s = raw.split(";", 1)[0].strip()
        if s.startswith("PLY_VEL("):
            pct = float(s[8:-1])
            speed["PTP"] = 0 < pct <= 100
            if not speed["PTP"]:
                found.append(Finding(fs, i, f"PTP speed {pct} % outside 0..100"))
        elif s.startswith("$VEL.CP"):
            v = float(s.split("=")[1])
            speed["LIN"] = 0 < v <= 2.0
            if not speed["LIN"]:
                found.append(Finding(fs, i, f"$VEL.CP {v} m/s outside 0..2"))
        m = _MOVE.match(s)
        if m:
            kind, point = m.groups()
            if not speed[kind]:
                found.append(Finding(fs, i, f"{kind} {point} without a speed set before it"))
            want = "E6AXIS" if kind == "PTP" else "E6POS"
            if point not in declared or declared[point][0] != want:
                found.append(Finding(fs, i, f"{kind} {point}: no {want} {point} declared in the .dat"))
    for i, raw in enumerate(src.splitlines(), 1):
        if "WAIT SEC" not in raw:
            continue
        if float(raw.split("WAIT SEC", 1)[1].split(";")[0]) < 0:
            found.append(Finding(fs, i, "negative WAIT SEC"))
    return found


def checked(src: str, dat: str, prog: Program, names: tuple[str, str]) -> None:
    found = check(src, dat, prog.model, prog.track, names)
    if found:
        raise InputError(f"KRL check failed: {found[0]} ({len(found)} problems)")
