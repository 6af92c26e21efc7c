"""Progress feedback of long operators: the window manager's progress indicator and the status bar.

The pipeline reports ``(fraction, message)``; :class:`Progress` forwards it to whatever UI exists
(nothing in background mode) and maps sub-steps (plan, then simulate) onto one 0..1 range.
"""

from __future__ import annotations

from collections.abc import Callable

ProgressFn = Callable[[float, str], None]


def _workspace():
    import bpy

    return getattr(bpy.context, "workspace", None)


class Progress:
    """Context manager: ``with Progress(context, "Plan") as progress: progress(0.5, "solving")``."""

    def __init__(self, context, title: str) -> None:
        self.wm = getattr(context, "window_manager", None)  # survives loading a file; workspaces may not
        self.title = title
        self.fraction = 0.0
        self.message = ""

    def __enter__(self) -> Progress:
        if self.wm is not None:
            self.wm.progress_begin(0.0, 1.0)
        self(0.0, "starting")
        return self

    def __call__(self, fraction: float, message: str) -> None:
        self.fraction = min(1.0, max(0.0, float(fraction)))
        self.message = message
        if self.wm is not None:
            self.wm.progress_update(self.fraction)
        workspace = _workspace()
        if workspace is not None:
            workspace.status_text_set(f"PlyTeam {self.title}: {message} ({100 * self.fraction:.0f} %)")

    def part(self, lo: float, hi: float) -> ProgressFn:
        """A progress callback whose 0..1 lands on ``lo..hi`` of this one."""
        return lambda f, msg: self(lo + (hi - lo) * min(1.0, max(0.0, float(f))), msg)

    def __exit__(self, *exc) -> None:
        if self.wm is not None:
            self.wm.progress_end()
        workspace = _workspace()
        if workspace is not None:
            workspace.status_text_set(None)
