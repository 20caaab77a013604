"""Benchmark: simulator worlds, the episode runner, metrics and reports (paper section IV)."""
