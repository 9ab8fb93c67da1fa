"""liquidlab: nodes/script."""
