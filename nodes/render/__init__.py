"""liquidlab: nodes/render."""
