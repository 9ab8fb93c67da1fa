"""liquidlab: tools/verbs."""
