"""The known answers family's oracle part (to be written)."""

PART = None
