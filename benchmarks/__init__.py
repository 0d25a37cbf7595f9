"""Benchmarks of the hot path (issue 6): ``python -m benchmarks.run [--quick] [--grid]``."""
