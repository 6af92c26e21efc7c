"""Read the written KRL back into :class:`~.program.Program` s (the replay runs these, not the plan).

Reads exactly what :mod:`.krl` writes (one statement a line): the points of the ``.dat``, the ``;PLYTEAM``
machine-data lines, and the ``.src``'s timed spline blocks (segments, their parts, the path triggers),
dwells, outputs, counter and waits. Anything
else in the body is refused naming the file and line: a hand edit the replay cannot model is not
silently skipped.
"""

from __future__ import annotations

import re
from pathlib import Path

from ..base.errors import InputError
from ..inputs.io_map import RobotIo, SignalRange
from ..robot.catalogue import model_named
from ..robot.model import JOINTS, Track
from .program import Dwell, Move, Output, Point, Program, Publish, WaitPeer

_DECL = re.compile(r"^DECL (E6AXIS|E6POS|FRAME) (\w+)=\{(.*)\}$")
_SIGNAL = re.compile(r"^SIGNAL (\w+) \$(OUT|IN)\[(\d+)\] TO \$(OUT|IN)\[(\d+)\]$")
_SETUP = {
    "$BASE = BASE_CELL",
    "$TOOL = TOOL_BAR",
    "FOR I = 1 TO 6",
    "$ACC_AXIS[I] = 100",
    "ENDFOR",
    "$ACC_EXTAX[1] = 100",
    "PROGRESS = 0",
    "PTP XHOME",
}


def _vals(body: str) -> dict[str, float]:
    return {k: float(v) for k, v in (p.strip().split(" ", 1) for p in body.split(","))}


def _action(s: str, grippers: dict[str, int], where: str) -> Output | Publish:
    """``PROGRESS = k`` or ``$OUT[n] = TRUE|FALSE`` (a statement or a trigger's action)."""
    if s.startswith("PROGRESS = "):
        return Publish(int(s[11:]))
    n = int(s[5 : s.index("]")])
    g = next((g for g, k in grippers.items() if k == n), None)
    if g is None:
        raise InputError(f"{where}: $OUT[{n}] drives no gripper of the .dat's I/O map")
    return Output(n, s.endswith("TRUE"), g)


def read_program(src_path: Path, dat_path: Path) -> Program:
    src, dat = src_path.read_text(encoding="utf-8"), dat_path.read_text(encoding="utf-8")
    robot = model = e1 = e1dir = None
    warning = None
    grippers: dict[str, int] = {}
    peers: dict[str, str] = {}
    frames: dict[str, tuple] = {}
    axes: dict[str, tuple] = {}
    carts: dict[str, tuple] = {}
    for i, raw in enumerate(dat.splitlines(), 1):
        s = raw.strip()
        where = f"{dat_path}:{i}"
        if s.startswith(";plyteam export of plan"):
            robot = s.split(": robot ", 1)[1].rsplit(" (", 1)[0]
        elif s.startswith(";WARNING: "):
            warning = s[10:]
        elif s.startswith(";PLYTEAM MODEL "):
            model = model_named(s[15:], where)
        elif s.startswith(";PLYTEAM E1 "):
            lo, hi, v, a = (float(x) for x in s.split()[2:])
            e1 = Track(lo, hi, v, a)
        elif s.startswith(";PLYTEAM E1DIR "):
            e1dir = tuple(float(x) for x in s.split()[2:])
        elif s.startswith(";PLYTEAM GRIPPER "):
            _, _, n, g = s.split(" ", 3)
            grippers[g] = int(n)
        elif s.startswith(";PLYTEAM PEER "):
            _, _, short, rid = s.split(" ", 3)
            peers[short] = rid
        elif (m := _DECL.match(s)) is not None:
            kind, name, body = m.groups()
            v = _vals(body)
            if kind == "FRAME":
                frames[name] = tuple(v[k] for k in "XYZABC")
            elif kind == "E6AXIS":
                axes[name] = (*(v[j] for j in JOINTS), v["E1"])
            else:
                carts[name] = (tuple(v[k] for k in "XYZABC"), v["E1"])
    if robot is None or model is None or e1 is None or e1dir is None:
        raise InputError(f"{dat_path}: not a plyteam program (no robot, model or E1 machine-data lines)")
    points = [Point(name[1:], q) for name, q in axes.items() if name.startswith("XP")]
    steps: list = []
    progress = None
    ins: dict[str, SignalRange] = {}
    body = False
    block: list[tuple[Move, list]] | None = None  # an open SPLINE: its moves with their triggers
    triggers: list = []
    total = None
    for i, raw in enumerate(src.splitlines(), 1):
        s = raw.split(";", 1)[0].strip()
        where = f"{src_path}:{i}"
        if not s or s.startswith("&"):
            continue
        if s.startswith("DEF "):
            if body:
                break  # the local subprogram PLY_VEL
            body = True
            continue
        if s == "END":
            break
        if (m := _SIGNAL.match(s)) is not None:
            name, kind, first, _, last = m.groups()
            rng = SignalRange(int(first), int(last))
            if name == "PROGRESS":
                progress = rng
            else:
                ins[peers[name[5:]]] = rng
        elif s in _SETUP or s.startswith("$OUT[") and s.endswith("= FALSE") and not steps:
            continue
        elif s.startswith("PLY_VEL("):
            if float(s[8:-1]) != 100.0 and steps:
                raise InputError(f"{where}: the replay models timed blocks at PLY_VEL(100) only: {s!r}")
        elif s == "SPLINE":
            block, total = [], None
        elif s == "TIME_BLOCK START" and block is not None:
            continue
        elif s.startswith("TRIGGER WHEN PATH = 0 DELAY = 0 DO ") and block is not None:
            triggers.append(_action(s[35:].removesuffix(" PRIO = -1").strip(), grippers, where))
        elif s.startswith("SPTP X") and block is not None:
            block.append((Move(s[6:], 0.0), triggers))
            triggers = []
        elif s.startswith("TIME_BLOCK PART = ") and block:
            mv, tr = block[-1]
            block[-1] = (Move(mv.point, float(s[18:])), tr)
        elif s.startswith("TIME_BLOCK END = ") and block:
            total = float(s[17:])
        elif s == "ENDSPLINE" and block is not None:
            parts = sum(mv.seconds for mv, _ in block)
            if total is None or parts <= 0 or triggers:
                raise InputError(
                    f"{where}: a SPLINE block without its TIME_BLOCK END or with a dangling TRIGGER"
                )
            for mv, tr in block:
                steps.append(Move(mv.point, mv.seconds * total / parts))
                steps.extend(tr)
            block = None
        elif block is not None:
            raise InputError(f"{where}: statement the replay cannot model inside a SPLINE block: {s!r}")
        elif s.startswith("WAIT SEC "):
            steps.append(Dwell(float(s[9:])))
        elif s.startswith("WAIT FOR PEER_"):
            short, count = s[14:].split(" >= ")
            steps.append(WaitPeer(peers[short], int(count)))
        elif s.startswith(("PROGRESS = ", "$OUT[")):
            steps.append(_action(s, grippers, where))
        else:
            raise InputError(f"{where}: statement the replay cannot model: {s!r}")
    if progress is None:
        raise InputError(f"{src_path}: no SIGNAL PROGRESS declaration")
    if block is not None:
        raise InputError(f"{src_path}: SPLINE without ENDSPLINE")
    return Program(
        robot,
        model,
        e1,
        RobotIo(grippers, progress, ins),
        axes["XHOME"],
        frames["BASE_CELL"],
        e1dir,
        tuple(points),
        tuple(steps),
        warning,
    )


def read_programs(folder: Path) -> dict[str, Program]:
    """Every ``*.src`` with its ``.dat`` in ``folder``, by robot id."""
    srcs = sorted(Path(folder).glob("*.src"))
    if not srcs:
        raise InputError(f"{folder}: no .src programs")
    out = {}
    for s in srcs:
        d = s.with_suffix(".dat")
        if not d.exists():
            raise InputError(f"{s}: no {d.name} beside it")
        p = read_program(s, d)
        out[p.robot] = p
    return out
