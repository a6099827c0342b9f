"""The planted physics bugs family's report part (to be written)."""

PART = None
