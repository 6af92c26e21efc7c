"""Parallel rendering from one baked scene: frame ranges rendered by worker processes, joined losslessly.

The unit of work is a *frame range of a saved .blend*: the .blend carries the render settings and the
cloth caches marked baked (``ptcache.bake_from_cache``: the frames the simulation pass already
computed, nothing is simulated again), so any process that opens it renders the same pictures — a
local worker here, or a render-farm node (docs/simulation.md). Each range is an AVI that starts on a
key frame (MPEG-4 part 2, one GOP per second restarts at the range's first frame), so the ranges are
joined by remuxing their packets with shifted timestamps (PyAV), without decoding or re-encoding.

Run one range: ``python -m plyteam.plyteam_addon.render.farm SCENE.blend FIRST LAST OUT.avi``; join parts:
``python -m plyteam.plyteam_addon.render.farm --join OUT.avi PART.avi...`` (the render jobs of
``plyteam simulate --jobs``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from ...core.base import atomic
from ...core.base.errors import PlyteamError
from ...core.model.sim_jobs import frame_ranges


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def join_avi(parts: list[Path], out_path: str | Path) -> Path:
    """Concatenate AVIs of one stream (same codec and size) into ``out_path`` by remuxing (atomic).

    Every part must start on a key frame; its packets keep their order and get timestamps shifted by
    the frames before them, so the joined file has each frame once, in order, as encoded.
    """
    import av

    out_path = Path(out_path)
    with atomic.atomic_path(out_path, suffix=".avi") as tmp:
        with av.open(str(tmp), "w", format="avi") as dst:
            ost = None
            offset = 0
            for part in parts:
                with av.open(str(part)) as src:
                    ist = src.streams.video[0]
                    if ost is None:
                        ost = dst.add_stream_from_template(ist)
                    elif ist.codec_context.name != ost.codec_context.name or (
                        ist.codec_context.width,
                        ist.codec_context.height,
                    ) != (ost.codec_context.width, ost.codec_context.height):
                        raise PlyteamError(f"{part}: codec or size differs from the first range; cannot join")
                    last = -1
                    first_packet = True
                    for pkt in src.demux(ist):
                        if pkt.dts is None and pkt.pts is None:
                            continue  # the demuxer's end-of-stream flush packet
                        if first_packet and not pkt.is_keyframe:
                            raise PlyteamError(
                                f"{part}: does not start on a key frame; cannot join without re-encoding"
                            )
                        first_packet = False
                        ts = pkt.pts if pkt.pts is not None else pkt.dts
                        last = max(last, ts)
                        if pkt.pts is not None:
                            pkt.pts += offset
                        if pkt.dts is not None:
                            pkt.dts += offset
                        pkt.stream = ost
                        dst.mux(pkt)
                    offset += last + 1
        tmp.chmod(0o644)
    return out_path


def worker_command(blend: Path, first: int, last: int, out: Path) -> list[str]:
    """The child that renders ``first..last`` of ``blend`` to ``out`` (the bpy module's Python)."""
    return [
        sys.executable,
        "-m",
        "plyteam.plyteam_addon.render.farm",
        str(blend),
        str(first),
        str(last),
        str(out),
    ]


def _die_with_parent() -> None:
    """In a worker (Linux): be killed when the process that started it dies, so a killed or
    interrupted simulation leaves no renderer behind."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def render_parallel(
    save_scene: Callable[[Path], Path],
    first: int,
    last: int,
    out_path: str | Path,
    workers: int,
    progress: Callable[[float, str], None] | None = None,
) -> Path:
    """Save the scene once (``save_scene(path)``), render ``workers`` ranges in children, join them."""
    out_path = Path(out_path)
    ranges = frame_ranges(first, last, workers)
    out_path.parent.mkdir(parents=True, exist_ok=True)  # as the atomic write of a single render would
    # named like the atomic writes' temporary files, so an interrupted command clears it with them
    with tempfile.TemporaryDirectory(prefix=f".{out_path.name}.farm-", dir=out_path.parent) as d:
        blend = save_scene(Path(d) / "scene.blend")
        parts = [Path(d) / f"part_{a:06d}-{b:06d}.avi" for a, b in ranges]
        logs = [Path(d) / f"part_{k}.log" for k in range(len(ranges))]
        procs = []
        try:
            for (a, b), part, log in zip(ranges, parts, logs, strict=True):
                with log.open("wb") as fh:
                    procs.append(
                        subprocess.Popen(
                            worker_command(blend, a, b, part),
                            stdout=fh,
                            stderr=subprocess.STDOUT,
                            preexec_fn=_die_with_parent,
                        )
                    )
            for k, p in enumerate(procs):
                if p.wait() != 0 or not parts[k].exists():
                    tail = logs[k].read_text(errors="replace").strip().splitlines()[-3:]
                    raise PlyteamError(
                        f"render worker for frames {ranges[k][0]}-{ranges[k][1]} failed: " + " | ".join(tail)
                    )
                if progress is not None:
                    progress((k + 1) / len(procs), f"rendered frames {ranges[k][0]}-{ranges[k][1]}")
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
                    p.wait()
        return join_avi(parts, out_path)


def render_range(blend: str | Path, first: int, last: int, out: str | Path) -> Path:
    """Open ``blend`` (render settings and baked caches inside) and render ``first..last`` to ``out``."""
    import bpy

    from .video import render_video

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = int(first), int(last)
    return render_video(scene, out)


def main(argv: list[str]) -> int:
    if argv[:1] == ["--join"] and len(argv) >= 3:  # the parts of the job-split simulation's render jobs
        try:
            join_avi([Path(p) for p in argv[2:]], argv[1])
        except PlyteamError as exc:
            print(f"plyteam farm: error: {exc}", file=sys.stderr)
            return 2
        return 0
    if len(argv) != 4:
        print(
            "usage: python -m plyteam.plyteam_addon.render.farm SCENE.blend FIRST LAST OUT.avi",
            file=sys.stderr,
        )
        return 2
    try:
        blend, first, last, out = Path(argv[0]), int(argv[1]), int(argv[2]), Path(argv[3])
    except ValueError:
        print(f"plyteam farm: error: frames {argv[1]!r} {argv[2]!r}: expected integers", file=sys.stderr)
        return 2
    if not blend.is_file():
        print(f"plyteam farm: error: {blend}: no such .blend", file=sys.stderr)
        return 2
    if last < first:
        print(f"plyteam farm: error: frame range {first}..{last} is empty", file=sys.stderr)
        return 2
    try:
        render_range(blend, first, last, out)
    except PlyteamError as exc:
        print(f"plyteam farm: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
