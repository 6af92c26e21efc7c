"""The simulation's options, defined once: each one's default, range, unit and command-line flag.

``plyteam simulate`` builds its argparse options from :data:`OPTIONS`, passes them to the Blender child
(``plyteam_addon.sim.batch``) with :func:`child_argv`, which parses them with the same definition;
the pipeline takes a :class:`SimOptions` and checks it with :func:`check`; the add-on's panel takes its
defaults and bounds from :func:`default` and :func:`bounds`. A default or range changed here changes
everywhere, and no option can reach the child under another name or unit.
"""

from __future__ import annotations

import argparse
import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

from ..base.errors import InputError


class RenderEngine(enum.StrEnum):
    WORKBENCH = "workbench"
    CYCLES = "cycles"


def parse_resolution(text: str) -> tuple[int, int]:
    w, _x, h = str(text).lower().partition("x")
    if not (w.isascii() and w.isdigit() and h.isascii() and h.isdigit()):
        raise InputError(f"--resolution {text!r}: expected WxH, e.g. 640x360")
    return int(w), int(h)


def parse_camera(text: str) -> tuple[float, float, float]:
    try:
        cam = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        cam = ()
    if len(cam) != 3 or not all(math.isfinite(c) for c in cam):
        raise InputError(f"--camera {text!r}: expected X,Y,Z (metres)")
    return cam  # type: ignore[return-value]


@dataclass(frozen=True)
class Option:
    """One simulation option as the command line names it; ``scale`` converts the flag's unit to the
    field's (``--cloth-step-ms`` is milliseconds, ``SimOptions.step_s`` seconds)."""

    field: str
    flag: str
    help: str
    kind: type  # int, float, bool, str (parsed by ``parse``)
    lo: float | None = None
    hi: float | None = None
    scale: float = 1.0
    parse: Callable[[str], Any] | None = None
    show: Callable[[Any], str] = str
    choices: tuple[str, ...] | None = None
    #: only the batch child takes it directly (not ``plyteam simulate``)
    batch_only: bool = False

    @property
    def dest(self) -> str:
        return self.flag.removeprefix("--").replace("-", "_")


@dataclass(frozen=True)
class SimOptions:
    """How to simulate and render. ``time_scale`` = process seconds per video second (speed-up)."""

    engine: RenderEngine = RenderEngine.WORKBENCH
    resolution: tuple[int, int] = (640, 360)
    fps: int = 24
    time_scale: float = 20.0
    samples: int = 8
    frame_start: int | None = None  # None = whole plan
    frame_end: int | None = None
    #: a smoke test: low resolution, two plies, a coarse cloth (QUICK_*), short settling; not calibrated
    quick: bool = False
    #: low resolution, the first two plies, the calibrated cloth (what ``quick`` was before issue 22)
    few_plies: bool = False
    max_plies: int | None = None  # None = all
    # every ply's flat pattern is remeshed at this edge length (the cloth is calibrated at 20 mm, see
    # docs/simulation.md); None = the plybook's own meshes
    ply_resolution_mm: float | None = 20.0
    camera_location: tuple[float, float, float] | None = None  # metres; None = automatic
    settle_s: float = 4.0  # process seconds a released ply settles before it is frozen
    check_every: int = 2  # collision checks every N frames
    step_s: float = 0.02  # process seconds per cloth solver step (the calibrated step)
    workers: int | None = None  # render processes (frame ranges of one baked scene); None = the cores
    #: the robots and the cell only, no cloth plies (the motion check, plyteam_addon.sim.motion_check)
    robots_only: bool = False
    #: form plies laid on a doubly curved region with the conforming press (plyteam_addon/sim/press.py)
    press: bool = True

    def effective(self) -> SimOptions:
        """``few_plies``: 320×180, at most 2 plies, the calibrated cloth. ``quick``: a smoke test of the
        whole path, not of the physics: 2 plies, a coarse cloth (remeshed at ``QUICK_PLY_RESOLUTION_MM``,
        steps of ``QUICK_STEP_S``: about 35× fewer vertex-steps than the calibrated 20 mm / 20 ms, whose
        constants do not hold there), ``QUICK_SETTLE_S`` of settling, a small video of few frames
        rendered in this process (measured: docs/simulation.md, *Quick path*)."""
        if not (self.quick or self.few_plies):
            return self
        few = replace(
            self,
            resolution=(min(self.resolution[0], 320), min(self.resolution[1], 180)),
            max_plies=min(self.max_plies or 2, 2),
            check_every=max(self.check_every, 2),
        )
        if not self.quick:
            return few
        return replace(
            few,
            resolution=(
                min(self.resolution[0], QUICK_RESOLUTION[0]),
                min(self.resolution[1], QUICK_RESOLUTION[1]),
            ),
            fps=min(self.fps, QUICK_FPS),
            time_scale=max(self.time_scale, QUICK_TIME_SCALE),
            ply_resolution_mm=max(self.ply_resolution_mm or 0.0, QUICK_PLY_RESOLUTION_MM),
            step_s=max(self.step_s, QUICK_STEP_S),
            settle_s=min(self.settle_s, QUICK_SETTLE_S),
            workers=1,
        )

    @property
    def cloth_calibrated(self) -> bool:
        """Whether the cloth is the calibrated one: remeshed at 20 mm, steps of at most 20 ms."""
        opts = self.effective()
        return opts.ply_resolution_mm == CALIBRATED_PLY_RESOLUTION_MM and opts.step_s <= CALIBRATED_STEP_S


#: the cloth's calibration (the defaults of ``SimOptions``; docs/simulation.md, Plies)
CALIBRATED_PLY_RESOLUTION_MM = 20.0
CALIBRATED_STEP_S = 0.02
#: ``--quick``: 6.25× the edge (about 40× fewer vertices), 5× the step (stable there: a smoke run of the
#: sample's first two plies lands them 17-36 mm RMS off, no blow-up; at 150 mm 19-56 mm, at 200 mm P01
#: folds, 490 mm off); a video of 160×90 at 6 fps (19 frames on the sample: the render and the per-frame
#: work halve against 12 fps), 40× faster than the process, rendered without farm processes (each costs
#: a Blender start and a .blend). Measured: docs/simulation.md, *Quick path*
QUICK_PLY_RESOLUTION_MM = 125.0
QUICK_STEP_S = 0.1
QUICK_SETTLE_S = 1.0
QUICK_RESOLUTION = (160, 90)
QUICK_FPS = 6
QUICK_TIME_SCALE = 40.0


_BIG = 10_000_000
OPTIONS: tuple[Option, ...] = (
    Option("engine", "--engine", "renderer", str, choices=tuple(e.value for e in RenderEngine)),
    Option(
        "resolution",
        "--resolution",
        "WxH, each side in pixels",
        str,
        16,
        8192,
        parse=parse_resolution,
        show=lambda r: f"{r[0]}x{r[1]}",
    ),
    Option("fps", "--fps", "frames per second of the video", int, 1, 240),
    Option("time_scale", "--time-scale", "process seconds per video second", float, 0.01, 10_000),
    Option("samples", "--samples", "Cycles samples per pixel", int, 1, 4096),
    Option("max_plies", "--max-plies", "simulate only the first N plies picked", int, 1, _BIG),
    Option("frame_start", "--frame-start", "first frame (default 1)", int, 1, _BIG),
    Option("frame_end", "--frame-end", "last frame (default: the whole plan)", int, 1, _BIG),
    Option(
        "quick",
        "--quick",
        "a smoke test: two plies, a coarse cloth that is NOT the calibrated one (125 mm, 100 ms steps, "
        "1 s settling), a 160x90 video at 6 fps, 40x; the plan is checked while Blender starts",
        bool,
    ),
    Option(
        "few_plies",
        "--few-plies",
        "320x180, the first two plies picked, the calibrated cloth (a short run whose physics holds)",
        bool,
    ),
    Option(
        "ply_resolution_mm",
        "--ply-resolution-mm",
        "remesh every ply's flat pattern at this edge length (the cloth is calibrated at 20)",
        float,
        2.0,
        500.0,
    ),
    Option("settle_s", "--settle-s", "process seconds a released ply settles", float, 0.0, 600.0),
    Option(
        "step_s",
        "--cloth-step-ms",
        "longest process time per cloth solver step (default 20, calibrated: statics within 1 %%; "
        "<= 5 gives fibre-stiff tension at 4x the bake time; free fall of a stiff ply needs <= 2.5; "
        "docs/simulation.md)",
        float,
        0.5,
        100.0,
        scale=1000.0,
    ),
    Option(
        "workers",
        "--workers",
        "render frame ranges in N parallel processes from one baked scene (default: the cores)",
        int,
        1,
        256,
    ),
    Option(
        "camera_location",
        "--camera",
        "camera location X,Y,Z in metres",
        str,
        parse=parse_camera,
        show=lambda c: ",".join(repr(v) for v in c),
        batch_only=True,
    ),
    Option(
        "robots_only",
        "--robots-only",
        "the motion check: robots only, no cloth, no video; every frame and --substeps between",
        bool,
        batch_only=True,
    ),
)
BY_FIELD = {o.field: o for o in OPTIONS}
assert set(BY_FIELD) <= {f.name for f in fields(SimOptions)}


def default(name: str) -> Any:
    """The default of field ``name`` of :class:`SimOptions` (the panel's defaults come from here)."""
    return SimOptions.__dataclass_fields__[name].default


def bounds(name: str) -> tuple[float, float]:
    """The range of field ``name`` in the field's unit."""
    o = BY_FIELD[name]
    assert o.lo is not None and o.hi is not None, name
    return o.lo / o.scale, o.hi / o.scale


def _flag_default(o: Option) -> Any:
    value = default(o.field)
    if value is None or o.kind is bool:
        return value
    if o.parse is not None:
        return o.show(value)
    return o.kind(value * o.scale) if o.scale != 1.0 else value


def add_arguments(p: argparse.ArgumentParser, batch: bool = False) -> None:
    """The options as argparse arguments (``batch``: with the batch child's own)."""
    for o in OPTIONS:
        if o.batch_only and not batch:
            continue
        if o.kind is bool:
            p.add_argument(o.flag, action="store_true", help=o.help)
            continue
        p.add_argument(
            o.flag,
            type=o.kind if o.parse is None else str,
            default=_flag_default(o),
            choices=o.choices,
            metavar=None if o.choices else o.dest.upper(),
            help=o.help + (f" (default {_flag_default(o)})" if default(o.field) is not None else ""),
        )


def _range_text(o: Option) -> str:
    def num(v: float) -> str:
        return str(int(v)) if float(v).is_integer() else repr(v)

    what = "an integer" if o.kind is int else "a number"
    return f"{what} in {num(o.lo)}..{num(o.hi)}"  # type: ignore[arg-type]


def _check_flag_value(o: Option, v: Any) -> None:
    """``v`` in the flag's unit, as the command line gives it (argparse takes 'nan' and negatives)."""
    if v is None or o.kind is bool or o.choices:
        return
    if o.field == "resolution":
        w, h = parse_resolution(v) if isinstance(v, str) else v
        if not (16 <= w <= 8192 and 16 <= h <= 8192):
            raise InputError(
                f"--resolution {o.show((w, h))!r}: must be WxH with each side in 16..8192 pixels"
            )
        return
    if o.parse is not None:
        if isinstance(v, str):
            o.parse(v)  # refuses what it cannot read
        return
    if not (math.isfinite(v) and o.lo <= v <= o.hi):  # type: ignore[operator]
        raise InputError(f"{o.flag} {v}: must be {_range_text(o)}")


def check_args(args: argparse.Namespace) -> None:
    """Every option of ``args`` within its range, one line naming the flag otherwise."""
    for o in OPTIONS:
        if hasattr(args, o.dest):
            _check_flag_value(o, getattr(args, o.dest))


def check(options: SimOptions) -> None:
    """A :class:`SimOptions` within the same ranges (the pipeline's callers: operators, scripts)."""
    for o in OPTIONS:
        value = getattr(options, o.field)
        if value is None or o.kind is bool:
            continue
        if o.choices:
            if str(value) not in o.choices:
                raise InputError(f"{o.flag} {value!r}: choose {' or '.join(o.choices)}")
            continue
        _check_flag_value(o, value if o.parse is not None else value * o.scale)


def from_args(args: argparse.Namespace, **overrides: Any) -> SimOptions:
    """The :class:`SimOptions` of parsed arguments (options the parser did not define keep defaults)."""
    values: dict[str, Any] = {}
    for o in OPTIONS:
        if not hasattr(args, o.dest):
            continue
        v = getattr(args, o.dest)
        if v is None:
            values[o.field] = None
        elif o.parse is not None:
            values[o.field] = o.parse(v) if isinstance(v, str) else v
        elif o.choices:
            values[o.field] = RenderEngine(v)
        elif o.kind is bool:
            values[o.field] = bool(v)
        else:
            values[o.field] = v / o.scale if o.scale != 1.0 else v
    values.update(overrides)
    return SimOptions(**values)


def child_argv(args: argparse.Namespace) -> list[str]:
    """The options of ``args`` as the batch child's command line, exactly as given (same flags, units)."""
    argv: list[str] = []
    for o in OPTIONS:
        if o.batch_only or not hasattr(args, o.dest):
            continue
        v = getattr(args, o.dest)
        if o.kind is bool:
            argv += [o.flag] if v else []
        elif v is not None:
            argv += [o.flag, str(v)]
    return argv


def argv_of(options: SimOptions) -> list[str]:
    """A :class:`SimOptions` as the batch child's command line (flags in their own units), so a caller
    holding options, not parsed arguments (the add-on), starts the same child ``plyteam simulate`` does."""
    argv: list[str] = []
    for o in OPTIONS:
        v = getattr(options, o.field)
        if o.kind is bool:
            argv += [o.flag] if v else []
        elif v is None:
            continue
        elif o.parse is not None:
            argv += [o.flag, o.show(v)]
        elif o.choices:
            argv += [o.flag, str(v)]
        else:
            argv += [o.flag, repr(v * o.scale if o.scale != 1.0 else v)]
    return argv
