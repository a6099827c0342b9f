"""The scenario trajectories family's run part (to be written)."""

PART = None
