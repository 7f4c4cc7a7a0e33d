"""Input checks shared across the stack."""

from __future__ import annotations

import numpy as np


def finite_vector(x, n: int, name: str) -> np.ndarray:
    """``x`` as a float array of shape (n,), all finite; a ``ValueError`` naming ``name`` otherwise."""
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a}")
    return a
