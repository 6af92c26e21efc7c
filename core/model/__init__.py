"""What planners exchange: the instance, schedules, and the plan document."""
