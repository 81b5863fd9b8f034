"""Construction orders from geometry: what rests on what."""
