"""Procedural noise: deterministic hash, value noise and fBm, vectorised over points."""

from __future__ import annotations

import numpy as np

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_K = (np.uint64(0x9E3779B97F4A7C15), np.uint64(0xC2B2AE3D27D4EB4F), np.uint64(0x165667B19E3779F9), np.uint64(0x27D4EB2F165667C5))


def hash01(*ints: np.ndarray | int) -> np.ndarray:
    """Deterministic hash of integer arrays (broadcast together) to floats in [0, 1)."""
    with np.errstate(over="ignore"):
        h = np.zeros(np.broadcast(*[np.asarray(i) for i in ints]).shape, dtype=np.uint64)
        for k, v in enumerate(ints):
            v = np.asarray(v).astype(np.int64).astype(np.uint64)
            h = (h ^ (v * _K[k % 4] + np.uint64(k + 1))) * _M1
            h ^= h >> np.uint64(29)
        h ^= h >> np.uint64(30)
        h *= _M1
        h ^= h >> np.uint64(27)
        h *= _M2
        h ^= h >> np.uint64(31)
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def value_noise(p: np.ndarray, seed: np.ndarray | int) -> np.ndarray:
    """Smooth 3D value noise in [0, 1] at points p (N, 3); `seed` scalar or per point (N,)."""
    cell = np.floor(p)
    f = p - cell
    w = f * f * (3.0 - 2.0 * f)
    i = cell.astype(np.int64)
    out = np.zeros(len(p))
    for dx in (0, 1):
        wx = w[:, 0] if dx else 1.0 - w[:, 0]
        for dy in (0, 1):
            wy = w[:, 1] if dy else 1.0 - w[:, 1]
            for dz in (0, 1):
                wz = w[:, 2] if dz else 1.0 - w[:, 2]
                out += wx * wy * wz * hash01(i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz, seed)
    return out


def fbm(p: np.ndarray, seed: np.ndarray | int, octaves: int = 3) -> np.ndarray:
    """Fractal sum of value noise, normalised to [0, 1]."""
    total, amp, norm = np.zeros(len(p)), 1.0, 0.0
    for k in range(octaves):
        total += amp * value_noise(p * (2.0**k) + 17.0 * k, np.asarray(seed) * 7 + k)
        norm += amp
        amp *= 0.5
    return total / norm
