"""The scenario trajectories family's report part (to be written)."""

PART = None
