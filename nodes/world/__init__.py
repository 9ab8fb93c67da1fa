"""What several nodes and the analysis share about the lab's world, pure: scene, geometry, rotations."""
