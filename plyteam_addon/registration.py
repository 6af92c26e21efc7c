"""Every Blender class of the add-on is registered here, from one tuple, in dependency order.

The PropertyGroup comes first (the scene pointer needs it), then the operators, then the panels
(parents before their subpanels). Unregistering walks the same tuple backwards, so a disable/enable
cycle leaves nothing behind.
"""

import bpy


def classes() -> tuple:
    from ..operators import CLASSES as OPERATOR_CLASSES
    from ..panels import CLASSES as PANEL_CLASSES
    from .properties import CLASSES as PROPERTY_CLASSES

    return (*PROPERTY_CLASSES, *OPERATOR_CLASSES, *PANEL_CLASSES)


def register() -> None:
    from . import properties

    for cls in classes():
        bpy.utils.register_class(cls)
    properties.attach()


def unregister() -> None:
    from . import properties

    properties.detach()
    for cls in reversed(classes()):
        bpy.utils.unregister_class(cls)
