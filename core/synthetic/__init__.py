"""Synthetic as-built data for tests and evaluation: clouds of a model built through a step."""
