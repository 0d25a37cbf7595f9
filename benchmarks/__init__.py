"""Benchmarks of the hot path: ``python -m benchmarks.run [--quick] [--grid]``."""
