"""The simulation as a child process the UI polls: Blender stays responsive and the open file untouched.

From the UI, Simulate, Render video and Plan and Simulate run the same batch entry ``plyteam simulate``
runs (``plyteam_addon.sim.batch``; inside Blender's own executable, Blender in the background), with
the baked scene saved as a ``.blend`` beside the report. A reader thread collects the child's
``[ 12.3%] message`` progress lines and the JSON report on its last line; the operator's timer reads
them on the main thread. Cancel ends the child's whole process group, so no Blender outlives it.

With Workers > 1 in the panel the child is ``plyteam simulate --jobs`` itself (:func:`jobs_command`):
the per-ply bake jobs on a Dask LocalCluster, whose worker processes are in the child's process group
(Cancel kills them, their Blender children die with them). It writes its typed report to the report
file and exits 1 when the checks flag a ply (a result, not a fault), so :class:`SimChild` reads the
report from the file it names when no JSON line came.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

from ...core.base import children
from ...core.base.errors import InputError, PlyteamError
from ...core.cli.commands.simulate import child_failure
from ...core.model.report import SimulationReport, simulation_from_json

_PROGRESS = re.compile(r"^\[\s*([0-9.]+)%\]\s*(.*)$")


def _wait_group_gone(pgid: int, timeout_s: float) -> None:
    """Until no process of the group is left: the child's own children (an OpenGL probe, render
    workers) take a moment to exit after SIGKILL, and are reaped by init, not by us."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return
        except PermissionError:  # the group id was reused by another user's process
            return
        time.sleep(0.05)


class SimChild:
    """``command`` started at once in its own session; poll :attr:`progress`, :attr:`done`, :meth:`result`."""

    def __init__(self, command: list[str], report_file: Path | None = None) -> None:
        self.command = command
        #: ``plyteam simulate --jobs``: the report is this file (written by this run), exit 1 = flagged
        self.report_file = report_file
        self._stale = _stamp(report_file)
        self.started = time.monotonic()
        self.progress: tuple[float, str] = (0.0, "starting Blender")
        self.lines: list[str] = []
        self._report: SimulationReport | None = None
        self._bad_report: InputError | None = None
        self._stderr = ""
        self._cancelled = False
        self._proc = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
            preexec_fn=children.die_with_parent,
        )
        self._err_thread = threading.Thread(target=self._read_err, daemon=True, name="plyteam-sim-err")
        self._out_thread = threading.Thread(target=self._read_out, daemon=True, name="plyteam-sim-out")
        self._err_thread.start()
        self._out_thread.start()

    def _read_out(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            line = line.rstrip("\n")
            m = _PROGRESS.match(line)
            if m:
                self.progress = (float(m.group(1)) / 100.0, m.group(2))
            elif line.startswith("{"):
                try:
                    self._report = simulation_from_json(json.loads(line), "the simulation child's report")
                except ValueError:
                    self.lines.append(line)
                except InputError as exc:  # read on the main thread, in result()
                    self._bad_report = exc
            elif "| Video append" not in line and "| Saved" not in line:
                self.lines.append(line)

    def _read_err(self) -> None:
        assert self._proc.stderr is not None
        self._stderr = self._proc.stderr.read()

    @property
    def pid(self) -> int:
        return self._proc.pid

    @property
    def done(self) -> bool:
        return self._proc.poll() is not None and not self._out_thread.is_alive()

    @property
    def elapsed_s(self) -> float:
        return time.monotonic() - self.started

    def wait(self, timeout: float | None = None) -> bool:
        try:
            self._proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return False
        self._out_thread.join(5)
        self._err_thread.join(5)
        return self.done

    def cancel(self) -> None:
        """End the child and everything it started (its render workers): the whole process group."""
        self._cancelled = True
        if self._proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self._proc.pid, signal.SIGKILL)
        self.wait(10)
        _wait_group_gone(self._proc.pid, 10.0)

    def result(self) -> SimulationReport:
        """The simulation report, or the child's own one-line error as a :class:`PlyteamError`."""
        if not self.done:
            raise RuntimeError("simulation child still running")
        self._err_thread.join(5)
        code = self._proc.returncode
        if self._cancelled:
            raise PlyteamError("cancelled: the simulation child was stopped, nothing written")
        fresh = self.report_file is not None and _stamp(self.report_file) not in (None, self._stale)
        if fresh and code in (0, 1) and self._report is None:  # written by this run
            assert self.report_file is not None
            self._report = simulation_from_json(
                json.loads(self.report_file.read_text(encoding="utf-8")), str(self.report_file)
            )
            if code == 1 and not self._report.ok:
                return self._report  # flagged plies, or a failed bake job: a result
        failure = child_failure(code, self._stderr, self._report)
        if failure is not None and self._bad_report is not None and code == 0:
            raise self._bad_report
        if failure is not None:
            raise failure
        assert self._report is not None
        return self._report


def _stamp(path: Path | None) -> int | None:
    """A file's modification time (ns), None when absent: tells this run's report from an older one."""
    try:
        return None if path is None else path.stat().st_mtime_ns
    except OSError:
        return None


def jobs_prefix() -> list[str] | None:
    """``plyteam simulate`` from here (its ``--jobs`` runs the bakes on Dask), or None inside Blender's
    own executable, whose Python has neither the bpy module the jobs' children run on nor dask."""
    import sys

    import bpy

    binary = bpy.app.binary_path
    if binary and Path(binary).resolve() != Path(sys.executable).resolve():
        return None
    root = __package__.split(".")[0] if __package__ and __package__.count(".") >= 2 else "plyteam"
    return [sys.executable, "-m", f"{root}.core", "simulate"]


def jobs_command(
    prefix: list[str],
    plan: Path,
    report: Path,
    blend: Path,
    video: Path | None,
    argv: list[str],
    workers: int,
) -> list[str]:
    """``plyteam simulate PLAN --jobs --workers N`` with the outputs and the simulation options."""
    cmd = [*prefix, str(plan), "--jobs", "--report", str(report), "--blend", str(blend)]
    if video is not None:
        cmd += ["--out", str(video)]
    rest, k = [], 0
    while k < len(argv):  # the option's own --workers is replaced by the jobs' count
        if argv[k] == "--workers":
            k += 2
            continue
        rest.append(argv[k])
        k += 1
    return cmd + rest + ["--workers", str(workers)]


def command(
    prefix: list[str], plan: Path, report: Path, blend: Path, video: Path | None, argv: list[str]
) -> list[str]:
    """The batch child's command line: the plan, its outputs and the simulation options."""
    cmd = [*prefix, str(plan), "--json", "--report", str(report), "--blend", str(blend)]
    if video is not None:
        cmd += ["--out", str(video)]
    return cmd + argv
