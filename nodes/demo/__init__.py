"""Demo nodes: a talker and a listener, the smallest graph (and test fixtures for the runtime)."""
