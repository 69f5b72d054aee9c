"""Benchmarks (`make bench`). Timing goals live here, never in unit tests."""
