"""Faster-than-real-time simulation: the tick loop, one run into a run directory, comparisons."""
