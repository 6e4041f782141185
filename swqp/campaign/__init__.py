"""Randomized scenario families and campaigns over them (placeholder, filled below)."""
