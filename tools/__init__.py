"""liquidlab: tools."""
