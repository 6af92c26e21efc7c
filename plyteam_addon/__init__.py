"""The bpy layer: builds, simulates, checks and renders a lay-up scene from a ``plyteam.plan/1`` JSON."""
