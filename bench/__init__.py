"""Benchmarks: speed measured against named peers, side by side in one process."""
