"""The common protocol of the ``plyteam.*`` operators: progress, and errors as reports, never tracebacks."""

from __future__ import annotations

import traceback

from ..core.errors import PlyteamError
from .progress import Progress


class PlyteamOperator:
    """Mixin: subclasses set ``title`` and implement ``run(settings, progress) -> str`` (the INFO line)."""

    bl_options = {"REGISTER"}
    title = "PlyTeam"

    @classmethod
    def poll(cls, context) -> bool:
        return context.scene is not None and hasattr(context.scene, "plyteam")

    def execute(self, context):
        settings = context.scene.plyteam
        try:
            with Progress(context, self.title) as progress:
                message, warning = self.run(settings, progress)
        except PlyteamError as exc:
            self.report({"ERROR"}, f"{self.title}: {exc}")
            return {"CANCELLED"}
        except Exception as exc:  # a bug: keep the traceback in the console, show one line in the UI
            traceback.print_exc()
            self.report({"ERROR"}, f"{self.title} failed: {type(exc).__name__}: {exc} (details in the console)")
            return {"CANCELLED"}
        finally:
            for area in getattr(context.screen, "areas", ()) or ():
                area.tag_redraw()
        if warning:
            self.report({"WARNING"}, warning)
        self.report({"INFO"}, message)
        return {"FINISHED"}

    def run(self, settings, progress) -> tuple[str, str | None]:
        raise NotImplementedError


def flagged_message(result: dict) -> str | None:
    """The warning to show when the simulation found a collision or a breakaway."""
    from ..plyteam_addon.properties import flags

    found = flags(result)
    return f"simulation flagged: {', '.join(found)} (see the report)" if found else None
