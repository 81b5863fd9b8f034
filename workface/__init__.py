"""Workface: stage construction materials from detected construction progress."""

__version__ = "0.1.0"
