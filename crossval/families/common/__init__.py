"""What several check families share (drawing, row and deadline helpers, formatting)."""
