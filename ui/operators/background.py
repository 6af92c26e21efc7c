"""A function call in a worker thread, polled from a modal operator's timer.

Only pure work runs there (planning: Python and the ENHSP/CP-SAT engines); everything that touches
bpy data stays on the main thread, where Blender requires it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any


class BackgroundCall:
    """``fn(*args)`` started at once in a daemon thread; :meth:`result` returns it or re-raises."""

    def __init__(self, fn: Callable[..., Any], *args: Any) -> None:
        self.started = time.monotonic()
        self._value: Any = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(
            target=self._run, args=(fn, args), daemon=True, name=f"plyteam-{getattr(fn, '__name__', 'job')}"
        )
        self._thread.start()

    def _run(self, fn: Callable[..., Any], args: tuple) -> None:
        try:
            self._value = fn(*args)
        except BaseException as exc:  # handed to the main thread by result()
            self._error = exc

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    @property
    def elapsed_s(self) -> float:
        return time.monotonic() - self.started

    def wait(self, timeout: float | None = None) -> bool:
        self._thread.join(timeout)
        return self.done

    def result(self) -> Any:
        if not self.done:
            raise RuntimeError("background call still running")
        if self._error is not None:
            raise self._error
        return self._value
