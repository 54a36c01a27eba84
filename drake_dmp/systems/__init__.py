"""Thin Drake systems around the numeric core."""
