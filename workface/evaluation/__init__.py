"""Evaluation: the paper's experiments reproduced end to end (simulator, reconstruction, detection)."""
