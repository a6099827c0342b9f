"""The the paper's table 1 family's run part (to be written)."""

PART = None
