"""plyteam: plan and simulate robot teams laying up CFRP plies.

This folder is both the Blender extension (``blender_manifest.toml`` beside this file) and, installed
outside Blender, the ``plyteam`` package. Importing it never imports bpy: only :func:`register` does,
so ``plyteam.core`` is usable from plain Python.
"""

__version__ = "0.1.0"


def register() -> None:
    from .ui import registration

    registration.register()


def unregister() -> None:
    from .ui import registration

    registration.unregister()
