"""Readers, one per on-disk format; each returns a validated Scene."""
