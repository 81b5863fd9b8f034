"""Synthetic as-built data for tests and evaluation: clouds of a model built through a step (``cloud``), and the
box mesh synthetic scenes and the simulator's props are made of (``shapes``)."""
