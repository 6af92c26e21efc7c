"""What the scene's motion is made of, without bpy: layout, timeline, kinematics, cloth."""
