"""liquidlab: nodes/replay."""
