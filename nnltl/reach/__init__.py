"""Reachability: the backend contract, the reach cache, fixed points, the set trace, the bench."""
