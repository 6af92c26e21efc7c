"""The bpy scene: build, bake, check (pipeline, rigs, plies, contact, checks, batch)."""
