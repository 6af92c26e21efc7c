"""The common protocol of the ``plyteam.*`` operators: progress, and errors as reports, never tracebacks.

Operators that plan first (Plan, Plan and Simulate) run the planner in a worker thread when invoked from
the UI, so Blender stays responsive during a long solve; from scripts and in background mode
(``execute``) they run in line.
"""

from __future__ import annotations

import traceback

import bpy

from ...core.base.errors import PlyteamError
from ..properties import flags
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

    def after_plan(self, settings, doc: dict, progress) -> Outcome:
        raise NotImplementedError

    def after_background_plan(self, settings, doc: dict, progress) -> Outcome:
        """What follows a plan solved in the worker thread (inside ``modal``); default: ``after_plan``."""
        return self.after_plan(settings, doc, progress)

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

    # -- from the UI: plan in a worker thread, poll it from a timer ------------------------------
    def invoke(self, context, event):
        if not self.plans_first or bpy.app.background or context.window is None:
            return self.execute(context)
        active = PlyteamOperator._active
        if active is not None and not active.done:  # (a finished one never blocks, even if abandoned)
            self.report({"ERROR"}, f"{self.title}: a plan is already being computed; wait for it")
            return {"CANCELLED"}
        try:
            self._request = jobs.plan_request(context.scene.plyteam)
        except PlyteamError as exc:
            self.report({"ERROR"}, f"{self.title}: {exc}")
            return {"CANCELLED"}
        self._progress = Progress(context, self.title).__enter__()
        self._call = BackgroundCall(jobs.execute_plan, self._request)
        PlyteamOperator._active = self._call
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        req, call = self._request, self._call
        if not call.done:
            share = min(0.95, call.elapsed_s / max(req.time_limit_s, 1.0))
            self._progress(
                self.plan_share * share,
                f"planning {req.plybook.name} ({req.approach}, {call.elapsed_s:.0f} s)",
            )
            return {"PASS_THROUGH"}
        context.window_manager.event_timer_remove(self._timer)
        PlyteamOperator._active = None

        def finish() -> Outcome:
            doc = call.result()
            settings = jobs.current_settings()
            jobs.store_plan(settings, doc, req.out)
            return self.after_background_plan(settings, doc, self._progress)

        return self._guarded(context, finish, self._progress)


def flagged_message(result: dict) -> str | None:
    """The warning to show when the simulation found a collision or a breakaway."""
    found = flags(result)
    if not found:
        return None
    more = f" and {len(found) - 1} more" if len(found) > 1 else ""
    return f"simulation flagged: {found[0]}{more} (see the report)"
