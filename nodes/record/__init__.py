"""The `record` node: records the graph from a launch description (`record` verb as a node)."""
