"""Per-ply analysis: gripper options, the arm's reach, feasibility, dependencies, durations."""
