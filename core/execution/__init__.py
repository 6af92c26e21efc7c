"""Robot programs out of a plan (KUKA KRL, ROS 2 bag, CSV), read back and replayed (docs/execution.md)."""
