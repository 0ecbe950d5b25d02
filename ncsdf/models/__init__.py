"""torch.nn modules (no Lightning): encodings, geometry, colour, variance."""
