"""liquidlab: nodes/mouse."""
