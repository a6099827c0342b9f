"""The known answers family's report part (to be written)."""

PART = None
