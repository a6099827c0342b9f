"""The closed loop family's run part (to be written)."""

PART = None
