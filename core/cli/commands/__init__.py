"""Subcommands of ``plyteam``. Each module defines ``HELP``, ``add_arguments(parser)`` and ``run(args)``."""

COMMANDS: tuple[str, ...] = ("analyze", "plan", "compare", "simulate", "drape", "generate", "export")
