"""The known answers family's run part (to be written)."""

PART = None
