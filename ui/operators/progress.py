"""Progress feedback of long operators: the window manager's progress indicator and the status bar.

The pipeline reports ``(fraction, message)``; :class:`Progress` forwards it to whatever UI exists and
maps sub-steps (plan, then simulate) onto one 0..1 range. The simulation loads a fresh file, which
may replace the window manager and the workspaces, so both are looked up anew at every call.
"""

from __future__ import annotations

from collections.abc import Callable

ProgressFn = Callable[[float, str], None]


def _ui():
    import bpy

    return getattr(bpy.context, "window_manager", None), getattr(bpy.context, "workspace", None)


class Progress:
    """Context manager: ``with Progress(context, "Plan") as progress: progress(0.5, "solving")``."""

    def __init__(self, context, title: str) -> None:
        self.title = title
        self.fraction = 0.0
        self.message = ""

    def __enter__(self) -> Progress:
        wm, _ = _ui()
        if wm is not None:
            wm.progress_begin(0.0, 1.0)
        self(0.0, "starting")
        return self

    def __call__(self, fraction: float, message: str) -> None:
        self.fraction = min(1.0, max(0.0, float(fraction)))
        self.message = message
        wm, workspace = _ui()
        if wm is not None:
            wm.progress_update(self.fraction)
        if workspace is not None:
            workspace.status_text_set(f"PlyTeam {self.title}: {message} ({100 * self.fraction:.0f} %)")

    def part(self, lo: float, hi: float) -> ProgressFn:
        """A progress callback whose 0..1 lands on ``lo..hi`` of this one."""
        return lambda f, msg: self(lo + (hi - lo) * min(1.0, max(0.0, float(f))), msg)

    def __exit__(self, *exc) -> None:
        wm, workspace = _ui()
        if wm is not None:
            wm.progress_end()
        if workspace is not None:
            workspace.status_text_set(None)
