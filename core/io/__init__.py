"""Files in and out: clouds, cameras, the report folder, written atomically."""
