"""Trajectory learning from multiple demonstrations (paper §4; learning side)."""
