"""Independent checks of a schedule and a plan: rules, spatial conflicts, workspaces."""
