"""Headless rendering to an AVI, written atomically; Workbench by default, Cycles as an option.

Workbench needs OpenGL; without a driver Blender aborts the whole process instead of raising, so it is
probed once in a child process and, failing that, Cycles is used with a warning. The child is the
Python running us when that is the bpy module; inside a real Blender ``sys.executable`` is Blender's
bundled Python, which has no bpy, so the child is Blender itself in background mode.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from functools import cache
from pathlib import Path

import bpy

from ...core.base import atomic
from ...core.base.errors import PlyteamError

_PROBE = """
import bpy, sys
bpy.ops.wm.read_factory_settings(use_empty=True)
s = bpy.context.scene
s.render.engine = 'BLENDER_WORKBENCH'
s.render.resolution_x, s.render.resolution_y, s.render.resolution_percentage = 16, 16, 100
cam = bpy.data.objects.new('c', bpy.data.cameras.new('c')); s.collection.objects.link(cam); s.camera = cam
s.render.filepath = sys.argv[sys.argv.index('--') + 1] if '--' in sys.argv else sys.argv[1]
bpy.ops.render.render(write_still=True)
"""


def probe_command(png: str, binary_path: str | None = None, executable: str | None = None) -> list[str]:
    """The child process that renders one Workbench still to ``png``.

    ``binary_path`` (default ``bpy.app.binary_path``) is empty for the bpy module and Blender's own
    executable inside Blender; there ``--python-exit-code`` makes a failing probe script exit non-zero
    (Blender exits 0 after a Python error otherwise) and the output path follows ``--``.
    """
    binary = bpy.app.binary_path if binary_path is None else binary_path
    python = sys.executable if executable is None else executable
    if binary and Path(binary).resolve() != Path(python).resolve():
        return [
            binary,
            "-b",
            "--factory-startup",
            "--python-exit-code",
            "1",
            "--python-expr",
            _PROBE,
            "--",
            png,
        ]
    return [python, "-c", _PROBE, png]


@cache
def opengl_available() -> bool:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        try:
            r = subprocess.run(probe_command(str(Path(d) / "probe.png")), capture_output=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired):
            return False
        return r.returncode == 0 and (Path(d) / "probe.png").exists()


def configure(
    scene: bpy.types.Scene, engine: str, resolution: tuple[int, int], fps: int, samples: int
) -> str:
    """Set engine, size, fps and AVI output; returns the engine actually used (may fall back)."""
    warnings = []
    if engine == "workbench" and not opengl_available():
        warnings.append("no OpenGL for Workbench: rendering with Cycles instead")
        engine = "cycles"
    r = scene.render
    if engine == "workbench":
        r.engine = "BLENDER_WORKBENCH"
        shading = scene.display.shading
        shading.light = "STUDIO"
        shading.color_type = "MATERIAL"
        shading.show_shadows = True
        scene.display.render_aa = "FXAA"  # 2× faster than 8 samples on llvmpipe, fine at 640×360
    elif engine == "cycles":
        r.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.cycles.samples = max(1, int(samples))
        scene.cycles.use_denoising = False
    else:
        raise PlyteamError(f"unknown render engine {engine!r}; choose workbench or cycles")
    r.resolution_x, r.resolution_y = int(resolution[0]), int(resolution[1])
    r.resolution_percentage = 100
    r.fps = int(fps)
    if hasattr(r.image_settings, "media_type"):  # Blender 5.0+: pick the video media type first
        r.image_settings.media_type = "VIDEO"
    r.image_settings.file_format = "FFMPEG"
    r.ffmpeg.format = "AVI"
    r.ffmpeg.codec = "MPEG4"
    r.ffmpeg.constant_rate_factor = "NONE"  # MPEG-4 part 2 is bitrate-driven: keep edges readable
    r.ffmpeg.video_bitrate = max(2000, int(resolution[0] * resolution[1] * fps / 2000))
    r.ffmpeg.gopsize = int(fps)
    r.use_file_extension = False
    for w in warnings:
        print(f"plyteam: warning: {w}", file=sys.stderr)
    return engine


def render_video(
    scene: bpy.types.Scene, out_path: str | Path, progress: Callable[[float, str], None] | None = None
) -> Path:
    """Render the scene's frame range to ``out_path`` (.avi); no file appears unless it completes."""
    out_path = Path(out_path)
    first, last = scene.frame_start, scene.frame_end
    total = last - first + 1

    def on_frame(sc, *_args) -> None:
        done = sc.frame_current - first + 1
        msg = f"rendered frame {sc.frame_current} ({done}/{total})"
        if progress:
            progress(done / total, msg)
        else:  # progress printed per frame exactly once: by the caller's callback, or here
            print(f"plyteam: {msg}", flush=True)

    with atomic.atomic_path(out_path, suffix=".avi") as tmp:
        scene.render.filepath = str(tmp)
        bpy.app.handlers.render_post.append(on_frame)
        try:
            result = bpy.ops.render.render(animation=True, scene=scene.name)
        finally:
            bpy.app.handlers.render_post.remove(on_frame)
        if "FINISHED" not in result:
            raise PlyteamError(f"{out_path}: rendering was cancelled; no video written")
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise PlyteamError(f"{out_path}: the renderer wrote no video")
        tmp.chmod(0o644)
    return out_path
