"""Atomic output: write to a temporary file beside the target, then rename over it.

A failure half-way leaves no partial file behind, which is the contract of every command. Within a
:func:`transaction` (the CLI opens one per command) the renames wait until the whole command has
succeeded, so a command's outputs (analysis and plots, plan, PDDL and Gantt chart) appear together
or not at all, and a failure leaves the previous files untouched. File-system faults (read-only
folder, no space, file too large) become one :class:`~core.base.errors.OutputError` line naming the file.
"""

from __future__ import annotations

import contextlib
import contextvars
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .errors import OutputError

_pending: contextvars.ContextVar[list[tuple[Path, Path]] | None] = contextvars.ContextVar(
    "plyteam_pending_outputs", default=None
)
_made_dirs: contextvars.ContextVar[list[Path] | None] = contextvars.ContextVar(
    "plyteam_made_dirs", default=None
)


def _fault(target: Path, exc: OSError) -> OutputError:
    return OutputError(f"cannot write {target}: {exc.strerror or exc}")


@contextlib.contextmanager
def transaction() -> Iterator[None]:
    """Publish every output written in the block when it ends without error; otherwise none of them.

    Nested transactions join the outer one.
    """
    if _pending.get() is not None:
        yield
        return
    pending: list[tuple[Path, Path]] = []
    made: list[Path] = []
    token, dirs_token = _pending.set(pending), _made_dirs.set(made)
    try:
        yield
    except BaseException:
        for tmp, _target in pending:
            with contextlib.suppress(OSError):
                tmp.unlink()
        for d in reversed(made):  # folders the command created for its outputs, if left empty
            with contextlib.suppress(OSError):
                d.rmdir()
        raise
    finally:
        _pending.reset(token)
        _made_dirs.reset(dirs_token)
    for k, (tmp, target) in enumerate(pending):
        try:
            os.replace(tmp, target)
        except OSError as exc:
            for rest, _t in pending[k:]:
                with contextlib.suppress(OSError):
                    rest.unlink()
            raise _fault(target, exc) from None


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str], suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``target``; it replaces ``target`` only if the block succeeds."""
    target = Path(target)
    try:
        made = _made_dirs.get()
        if made is not None:
            missing = [d for d in (target.parent, *target.parent.parents) if not d.exists()]
            made.extend(reversed(missing))  # outermost first
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=suffix or target.suffix, dir=target.parent
        )
        os.close(fd)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; outputs are ordinary readable files (no umask race)
    except OSError as exc:
        raise _fault(target, exc) from None
    tmp_path = Path(tmp)
    pending = _pending.get()
    published = False
    try:
        yield tmp_path
        if pending is not None:
            pending.append((tmp_path, target))
        else:
            os.replace(tmp_path, target)
        published = True
    except OSError as exc:
        raise _fault(target, exc) from None
    finally:
        if not published and tmp_path.exists():
            tmp_path.unlink()


def write_text(target: str | os.PathLike[str], text: str) -> None:
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json(target: str | os.PathLike[str], data: Any) -> None:
    try:
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    except ValueError as exc:  # a NaN or infinity that got past the loaders is a bug, named here
        raise ValueError(f"{target}: {exc}") from None
    write_text(target, text)
