"""liquidlab: launch."""
