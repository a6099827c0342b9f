"""The model files and parity family's report part (to be written)."""

PART = None
