"""Frequency-based Overlapping Patrol (fence patrol) with a realistic motion model."""
