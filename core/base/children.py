"""Child processes (ENHSP's JVM, the Blender child) that die with plyteam, even when it is SIGKILLed.

A killed parent runs no clean-up code, so the child must be told by the kernel: Linux's
``PR_SET_PDEATHSIG`` sends the child SIGKILL when the thread that started it dies. It is set in the child
between fork and exec (``preexec_fn``); where prctl does not exist the hook does nothing and the
callers' process-group clean-up (reap_java, simulate's _stop) remains the only guard.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import signal
import subprocess
import types
from collections.abc import Iterator
from typing import Any

PR_SET_PDEATHSIG = 1
_libc = None
with contextlib.suppress(OSError, TypeError):
    _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def die_with_parent() -> None:
    """``preexec_fn``: SIGKILL this (forked) child when its parent dies."""
    if _libc is None or not hasattr(_libc, "prctl"):
        return
    parent = os.getppid()
    _libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def killed_by(returncode: int | None) -> str | None:
    """The signal name a child's return code reports, None if it exited by itself."""
    if returncode is None or returncode >= 0:
        return None
    try:
        return signal.Signals(-returncode).name
    except ValueError:
        return f"signal {-returncode}"


@contextlib.contextmanager
def tied(module: Any, env: dict[str, str] | None = None) -> Iterator[list[subprocess.Popen]]:
    """Within the block, every ``module.subprocess.Popen`` child dies with us; yields the started processes.

    Used for Unified Planning's PDDL planner runner, which starts ENHSP's JVM without a death signal.
    ``env``: variables added to the children's environment (UP passes none of its own).
    """
    real = module.subprocess
    started: list[subprocess.Popen] = []

    def popen(*args: Any, **kwargs: Any) -> subprocess.Popen:
        if env:
            kwargs["env"] = {**(kwargs.get("env") or os.environ), **env}
        previous = kwargs.get("preexec_fn")

        def pre() -> None:
            die_with_parent()
            if previous is not None:
                previous()

        kwargs["preexec_fn"] = pre
        proc = real.Popen(*args, **kwargs)
        started.append(proc)
        return proc

    shim = types.SimpleNamespace(**{k: getattr(real, k) for k in dir(real) if not k.startswith("__")})
    shim.Popen = popen
    module.subprocess = shim
    try:
        yield started
    finally:
        module.subprocess = real
