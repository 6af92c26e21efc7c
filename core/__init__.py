"""plyteam core: pure Python (never imports bpy).

Plybook and cell loading, ply analysis, gripper options, dependencies, planning models, schedules and
the ``plyteam.plan/1`` JSON. Use it from the ``plyteam`` command or from Python.
"""
