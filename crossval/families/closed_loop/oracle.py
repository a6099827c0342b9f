"""The closed loop family's oracle part (to be written)."""

PART = None
