"""Stateless rendering functions: rays, ray-box bounds, NeuS sampling, alpha and compositing."""
