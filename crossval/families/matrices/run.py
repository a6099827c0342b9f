"""The mass matrix, bias and gravity family's run part (to be written)."""

PART = None
