"""liquidlab: nodes/liquid."""
