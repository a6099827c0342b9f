"""The model files and parity family's run part (to be written)."""

PART = None
