"""The scenario trajectories family's sweep part (to be written)."""

PART = None
