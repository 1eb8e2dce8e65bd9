"""Synthesis: a constrained ingress motion for a map point, and prediction for a layout nobody captured."""
