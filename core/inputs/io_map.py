"""A robot's I/O map in cell.json: which output drives which gripper, which signals the robots exchange.

Per robot (docs/cell.md, "I/O map"): ``"io": {"grippers": {GRIPPER: OUT, ...}, "progress_out": [FIRST,
LAST], "peer_progress_in": {ROBOT: [FIRST, LAST], ...}}``. A gripper's output on is its vacuum (or its
needles) on. ``progress_out`` is a group of outputs on which the robot's program publishes how many of
its points it has reached (a binary counter, lowest bit first); ``peer_progress_in`` names where each
other robot's counter is wired into this controller. The programs' handshakes wait on these inputs
(core/execution), so a wrong number here would drop a gripper or break a handshake: every clash is
refused where the cell enters, in one line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..base import validation
from ..base.errors import InputError

#: KSS 8.x: $OUT[1..4096] and $IN[1..4096]
MAX_IO = 4096
#: a counter fits a KRL INT (32-bit signed): at most 31 signals
MAX_COUNTER_BITS = 31
IO_KEYS = frozenset({"grippers", "progress_out", "peer_progress_in"})


@dataclass(frozen=True)
class SignalRange:
    """A group of consecutive signals ``first..last`` (a KRL SIGNAL declaration), lowest bit first."""

    first: int
    last: int

    @property
    def bits(self) -> int:
        return self.last - self.first + 1

    @property
    def max_count(self) -> int:
        return 2**self.bits - 1

    def numbers(self) -> range:
        return range(self.first, self.last + 1)


@dataclass(frozen=True)
class RobotIo:
    grippers: dict[str, int]  # gripper id -> $OUT number
    progress_out: SignalRange
    peer_progress_in: dict[str, SignalRange]  # other robot id -> $IN range its counter is wired to


def _number(v: Any, where: str) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= MAX_IO:
        raise InputError(f"{where} must be a signal number in 1..{MAX_IO}, not {validation._show(v)}")
    return v


def _range(v: Any, where: str) -> SignalRange:
    if not isinstance(v, list) or len(v) != 2:
        raise InputError(f"{where} must be [first, last] signal numbers, not {validation._show(v)}")
    first, last = _number(v[0], f"{where}[0]"), _number(v[1], f"{where}[1]")
    if not 1 <= last - first + 1 <= MAX_COUNTER_BITS:
        raise InputError(f"{where}: [{first}, {last}] must hold 1..{MAX_COUNTER_BITS} signals, first <= last")
    return SignalRange(first, last)


def parse_io(d: Any, where: str, grippers: tuple[str, ...], robots: tuple[str, ...], me: str) -> RobotIo:
    """``io`` of robot ``me`` (``grippers``: its gripper ids; ``robots``: every robot id of the cell)."""
    w = f"{where}: io"
    if not isinstance(d, dict):
        raise InputError(f"{w} must be an object, not {validation._show(d)}")
    validation.known_keys(d, IO_KEYS, w)
    gd = validation.obj(d, "grippers", w)
    outs: dict[int, str] = {}

    def claim(n: int, what: str) -> None:
        if n in outs:
            raise InputError(f"{w}: $OUT[{n}] is named twice ({outs[n]} and {what})")
        outs[n] = what

    mapped: dict[str, int] = {}
    for gid, n in gd.items():
        if gid not in grippers:
            raise InputError(f"{w}: grippers: {gid!r} is not a gripper of robot {me} ({', '.join(grippers)})")
        mapped[gid] = _number(n, f"{w}: grippers: {gid}")
        claim(mapped[gid], f"gripper {gid}")
    missing = [g for g in grippers if g not in mapped]
    if missing:
        raise InputError(f"{w}: grippers: no output for gripper {missing[0]}")
    progress = _range(d.get("progress_out"), f"{w}: progress_out")
    for n in progress.numbers():
        claim(n, "progress_out")
    pd = validation.obj(d, "peer_progress_in", w, {})
    ins: dict[int, str] = {}
    peers: dict[str, SignalRange] = {}
    for rid, rng in pd.items():
        if rid not in robots or rid == me:
            others = ", ".join(r for r in robots if r != me) or "none"
            raise InputError(f"{w}: peer_progress_in: {rid!r} is not another robot of the cell ({others})")
        peers[rid] = _range(rng, f"{w}: peer_progress_in: {rid}")
        for n in peers[rid].numbers():
            if n in ins:
                raise InputError(f"{w}: $IN[{n}] is named twice (progress of {ins[n]} and of {rid})")
            ins[n] = rid
    return RobotIo(mapped, progress, peers)


def check_peers(ios: dict[str, RobotIo], where: str) -> None:
    """Each robot's view of a peer's counter must be as wide as the counter the peer publishes."""
    for rid, io in ios.items():
        for peer, rng in io.peer_progress_in.items():
            theirs = ios.get(peer)
            if theirs is None:
                raise InputError(
                    f"{where}: robot {rid} io: peer {peer} has no io map to publish its progress"
                )
            if theirs.progress_out.bits != rng.bits:
                raise InputError(
                    f"{where}: robot {rid} io: peer_progress_in {peer} has {rng.bits} signals but robot "
                    f"{peer} publishes {theirs.progress_out.bits} on progress_out"
                )
