"""Shared plumbing of every stage: errors, atomic output, child processes, input validation."""
