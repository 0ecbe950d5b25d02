"""Small shared helpers (image conversion and logging)."""
