"""The known answers family's sweep part (to be written)."""

PART = None
