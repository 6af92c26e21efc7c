"""Blender operators ``plyteam.*``: Plan, Simulate, Plan and Simulate, Render video, Load simulated scene,
Export robot programs.

Each is a thin :class:`~.base.PlyteamOperator` over :mod:`.jobs`; the classes are registered from
:data:`CLASSES` by the root ``registration`` module.
"""

from .export import PLYTEAM_OT_export
from .plan import PLYTEAM_OT_plan
from .plan_and_simulate import PLYTEAM_OT_plan_and_simulate
from .render import PLYTEAM_OT_render
from .simulate import PLYTEAM_OT_load_simulated, PLYTEAM_OT_simulate

CLASSES: tuple = (
    PLYTEAM_OT_plan,
    PLYTEAM_OT_simulate,
    PLYTEAM_OT_plan_and_simulate,
    PLYTEAM_OT_render,
    PLYTEAM_OT_load_simulated,
    PLYTEAM_OT_export,
)
