"""The planted physics bugs family's run part (to be written)."""

PART = None
