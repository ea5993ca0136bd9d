"""Keeping time and sharing state across processes: the periodic clock and shared memory."""
