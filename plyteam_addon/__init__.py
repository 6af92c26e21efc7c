"""The Blender layer, by stage: ``motion`` (no bpy: what the scene's motion is made of), ``sim`` (the bpy
scene: build, bake, check) and ``render`` (video and pictures), driven by a ``plyteam.plan`` document."""
