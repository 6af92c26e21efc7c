"""Continuous clearance check of the plan's robot motion (no bpy): the rig's boxes, exact distances,
conservative advancement (docs/safety.md)."""
