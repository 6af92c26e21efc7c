"""One exception type for every user-facing failure.

The CLI turns a :class:`PlyteamError` into one line on stderr and exit code 2, so its message must name
the file or ply and the problem; anything else is a bug and keeps its traceback.
"""


class PlyteamError(Exception):
    """Bad input or an external fault (Java, ENHSP, rendering) the user can act on."""


class InputError(PlyteamError):
    """A plybook, cell, analysis or plan file that cannot be used as given."""


class PlanningError(PlyteamError):
    """The planner could not produce a valid schedule (unsolvable, crashed, failed validation)."""


class OutputError(PlyteamError):
    """An output cannot be written (read-only folder, no space left, file too large)."""
