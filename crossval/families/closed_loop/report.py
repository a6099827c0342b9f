"""The closed loop family's report part (to be written)."""

PART = None
