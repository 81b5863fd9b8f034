"""Session-scoped simulator renders shared by the photo-based tests (filled in by the simulator work)."""
