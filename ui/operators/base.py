"""The common protocol of the ``plyteam.*`` operators: progress, and errors as reports, never tracebacks.

Invoked from the UI, nothing long runs on Blender's main thread: the planner runs in a worker thread
(Plan, Plan and Simulate) and the simulation in the batch child (Simulate, Render video, Plan and
Simulate; :mod:`.child`), both polled from a modal timer with progress in the status bar; Esc cancels
the simulation child. The user's file is never replaced: the baked scene is saved beside the report and
appended only when asked (Load simulated scene). From scripts and in background mode (``execute``)
they run in line, in this Blender.
"""

from __future__ import annotations

import traceback
from pathlib import Path

import bpy

from ...core.base.errors import PlyteamError
from ...core.model.plan import Plan
from ...core.model.report import SimulationReport
from . import jobs
from .background import BackgroundCall
from .progress import Progress

Outcome = tuple[str, str | None]  # the INFO line, and a WARNING line or None


class PlyteamOperator:
    """Mixin: subclasses set ``title`` and implement ``run(settings, progress) -> Outcome``.

    Plan-first operators set ``plans_first`` and implement ``after_plan(settings, doc, progress)``
    instead; ``plan_share`` is the part of the progress bar the planning takes.
    """

    bl_options = {"REGISTER"}
    title = "PlyTeam"
    plans_first = False
    plan_share = 1.0
    #: from the UI, simulate in the batch child (``None``: no simulation; else whether it renders)
    child_renders: bool | None = None
    _active: BackgroundCall | None = None  # class-wide: one background plan at a time

    @classmethod
    def poll(cls, context) -> bool:
        return context.scene is not None and hasattr(context.scene, "plyteam")

    # -- in line (scripts, background mode, and everything after planning) -------------------------
    def execute(self, context):
        progress = Progress(context, self.title).__enter__()
        return self._guarded(context, lambda: self.run(context.scene.plyteam, progress), progress)

    def run(self, settings, progress) -> Outcome:
        if not self.plans_first:
            raise NotImplementedError
        doc = jobs.run_plan(settings, progress.part(0.0, self.plan_share))
        return self.after_plan(settings, doc, progress)

    def after_plan(self, settings, plan: Plan, progress) -> Outcome:
        raise NotImplementedError

    def _guarded(self, context, body, progress: Progress):
        """Run ``body`` and turn its outcome or failure into reports; always closes ``progress``."""
        try:
            message, warning = body()
        except PlyteamError as exc:
            self.report({"ERROR"}, f"{self.title}: {exc}")
            return {"CANCELLED"}
        except Exception as exc:  # a bug: keep the traceback in the console, show one line in the UI
            traceback.print_exc()
            self.report(
                {"ERROR"}, f"{self.title} failed: {type(exc).__name__}: {exc} (details in the console)"
            )
            return {"CANCELLED"}
        finally:
            progress.__exit__(None, None, None)
            for area in getattr(bpy.context.screen, "areas", None) or ():  # the file may have been replaced
                area.tag_redraw()
        if warning:
            self.report({"WARNING"}, warning)
        self.report({"INFO"}, message)
        return {"FINISHED"}

    # -- from the UI: plan in a worker thread, simulate in the batch child, poll both from a timer --
    def invoke(self, context, event):
        ui = not bpy.app.background and context.window is not None
        if not ui or not (self.plans_first or self.child_renders is not None):
            return self.execute(context)
        active = PlyteamOperator._active
        if active is not None and not active.done:  # (a finished one never blocks, even if abandoned)
            self.report({"ERROR"}, f"{self.title}: a plan or simulation is already running; wait for it")
            return {"CANCELLED"}
        self._call = self._child = None
        self._progress = Progress(context, self.title).__enter__()
        try:
            if self.plans_first:
                self._request = jobs.plan_request(context.scene.plyteam)
                self._call = BackgroundCall(jobs.execute_plan, self._request)
                PlyteamOperator._active = self._call
            else:
                self._start_child(context.scene.plyteam, 0.0)
        except PlyteamError as exc:
            self._progress.__exit__(None, None, None)
            self.report({"ERROR"}, f"{self.title}: {exc}")
            return {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _start_child(self, settings, share0: float) -> None:
        self._sim = jobs.sim_request(settings, render=bool(self.child_renders))
        self._child = jobs.start_simulation(self._sim)
        self._share0 = share0
        PlyteamOperator._active = self._child

    def _end_modal(self, context) -> None:
        context.window_manager.event_timer_remove(self._timer)
        PlyteamOperator._active = None

    def modal(self, context, event):
        if event.type == "ESC" and self._child is not None:
            self._child.cancel()
        elif event.type != "TIMER":
            return {"PASS_THROUGH"}
        if self._call is not None:
            return self._poll_plan(context)
        child = self._child
        if not child.done:
            f, msg = child.progress
            self._progress(self._share0 + (1.0 - self._share0) * f, f"{msg} (Esc cancels)")
            return {"PASS_THROUGH"}
        self._end_modal(context)

        def finish() -> Outcome:
            doc = child.result()
            outcome = jobs.finish_simulation(jobs.current_settings(), self._sim, doc)
            return self.after_child(outcome)

        return self._guarded(context, finish, self._progress)

    def _poll_plan(self, context):
        req, call = self._request, self._call
        if not call.done:
            share = min(0.95, call.elapsed_s / max(req.time_limit_s, 1.0))
            self._progress(
                self.plan_share * share,
                f"planning {Path(req.plybook_path).name} ({req.approach}, {call.elapsed_s:.0f} s)",
            )
            return {"PASS_THROUGH"}
        self._call = None
        settings = jobs.current_settings()

        def planned() -> Plan:
            plan = call.result()
            jobs.store_plan(settings, plan, req.out)
            return plan

        if self.child_renders is None:  # Plan: done
            self._end_modal(context)
            return self._guarded(
                context, lambda: self.after_plan(settings, planned(), self._progress), self._progress
            )
        try:  # Plan and Simulate: simulate the new plan in the child
            self._plan_doc = planned()
            self._start_child(settings, self.plan_share)
        except PlyteamError as exc:
            self._end_modal(context)
            failure = exc
            return self._guarded(context, lambda: _raise(failure), self._progress)
        return {"PASS_THROUGH"}

    def after_child(self, outcome) -> Outcome:
        """The report line of a simulation run in the child (Simulate, Render video)."""
        raise NotImplementedError


def _raise(exc: BaseException) -> Outcome:
    raise exc


def flagged_message(result: SimulationReport) -> str | None:
    """The warning to show when the simulation found a collision or a breakaway."""
    found = result.flagged
    if not found:
        return None
    more = f" and {len(found) - 1} more" if len(found) > 1 else ""
    return f"simulation flagged: {found[0]}{more} (see the report)"
