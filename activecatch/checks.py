"""Input checks shared across the stack."""

from __future__ import annotations

import math

import numpy as np


def finite_vector(x, n: int, name: str) -> np.ndarray:
    """``x`` as a float array of shape (n,), all finite; a ``ValueError`` naming ``name`` otherwise."""
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    # math.isfinite over a few floats: a fifth of np.isfinite(a).all()'s cost (every caller's n <= 11)
    if not all(map(math.isfinite, a.tolist())):
        raise ValueError(f"{name} must be finite, got {a}")
    return a


def clip(x, lo, hi):
    """np.clip(x, lo, hi), bit for bit (signed zeros and NaN included), without
    np.clip's dispatch overhead (~2.4 against ~1 us on a few joints): for the hot
    paths of the controllers and the twin's devices."""
    return np.minimum(np.maximum(x, lo), hi)
