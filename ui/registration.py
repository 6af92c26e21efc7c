"""Every Blender class of the add-on is registered here, from one tuple, in dependency order.

It sits at the extension's root, above the layers it wires together: ``operators`` and ``panels`` use
``plyteam_addon``, which never imports them back. The PropertyGroup comes first (the scene pointer
needs it), then the operators, then the panels (parents before their subpanels). Unregistering walks
the same tuple backwards, so a disable/enable cycle leaves nothing behind.
"""

import bpy

from . import properties
from .operators import CLASSES as OPERATOR_CLASSES
from .panels import CLASSES as PANEL_CLASSES

CLASSES: tuple = (*properties.CLASSES, *OPERATOR_CLASSES, *PANEL_CLASSES)


def classes() -> tuple:
    return CLASSES


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    properties.attach()


def unregister() -> None:
    properties.detach()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
