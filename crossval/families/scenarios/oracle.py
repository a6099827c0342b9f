"""The scenario trajectories family's oracle part (to be written)."""

PART = None
