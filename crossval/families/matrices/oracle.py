"""The mass matrix, bias and gravity family's oracle part (to be written)."""

PART = None
