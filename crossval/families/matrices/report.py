"""The mass matrix, bias and gravity family's report part (to be written)."""

PART = None
