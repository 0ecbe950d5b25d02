"""torch.nn modules (no Lightning): encodings, geometry, colour, density, normal compensation."""
