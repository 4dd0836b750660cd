"""Spanning-Tree Patrolling (area patrol): cycles, initialization, events, robot loss."""
