"""Every Blender class of the add-on is registered here, from one tuple, in dependency order."""

import bpy


def _classes() -> tuple:
    from ..operators import CLASSES as OPERATOR_CLASSES
    from ..panels import CLASSES as PANEL_CLASSES

    return (*OPERATOR_CLASSES, *PANEL_CLASSES)


def register() -> None:
    for cls in _classes():
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
