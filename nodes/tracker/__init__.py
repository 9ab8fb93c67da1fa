"""liquidlab: nodes/tracker."""
