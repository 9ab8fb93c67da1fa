"""liquidlab: nodes/runtime."""
