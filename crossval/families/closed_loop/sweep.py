"""The closed loop family's sweep part (to be written)."""

PART = None
