"""The the paper's table 1 family's report part (to be written)."""

PART = None
