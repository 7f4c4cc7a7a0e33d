"""FEG-to-WAM calibration from paired points (3.3, 6.2.1).

Both fits return ``(R_wam_feg, p_wam_feg)`` such that ``p_wam ~= R @ p_feg + t``
for every pair (``feg_points[i]``, ``wam_points[i]``): the FEG frame's pose in
the WAM frame.

* :func:`fit_planar` is the thesis's one-DOF least squares (eqs. 3.29-3.31): the
  z axes are assumed parallel, t overlaps the centroids and R is a rotation
  about z. Eq. 3.30 writes the residual with the matrix [[c, s], [-s, c]], which
  is Rz(-theta); with tan theta from eq. 3.31 that matrix is what maps FEG
  points onto WAM points, so the returned R is Rz(-theta).
* :func:`fit_rigid` is the full rotation 6.2.1 recommends: the SVD solution of
  the orthogonal Procrustes problem (Horn's closed form in matrix form) with
  the reflection guard det R = +1.
"""

from __future__ import annotations

import math

import numpy as np


def _pairs(feg_points, wam_points, n_min: int) -> tuple[np.ndarray, np.ndarray]:
    f = np.asarray(feg_points, dtype=float)
    w = np.asarray(wam_points, dtype=float)
    if f.ndim != 2 or f.shape[1] != 3 or w.shape != f.shape:
        raise ValueError(f"feg_points and wam_points must both be N x 3, got {f.shape} and {w.shape}")
    if f.shape[0] < n_min:
        raise ValueError(f"need at least {n_min} point pairs, got {f.shape[0]}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(w))):
        raise ValueError("points must be finite")
    return f, w


def planar_angle(feg_points, wam_points) -> float:
    """theta of eq. 3.31: tan theta = sum (r'_i x r_i) . z / sum r'_i . r_i, centred x-y parts.

    r_i are FEG points, r'_i WAM points, each relative to its centroid.
    """
    f, w = _pairs(feg_points, wam_points, 2)
    r = f[:, :2] - f[:, :2].mean(axis=0)
    rp = w[:, :2] - w[:, :2].mean(axis=0)
    num = float(np.sum(rp[:, 0] * r[:, 1] - rp[:, 1] * r[:, 0]))
    den = float(np.sum(rp[:, 0] * r[:, 0] + rp[:, 1] * r[:, 1]))
    if math.hypot(num, den) <= 1e-12 * max(1.0, float(np.sum(r * r))):
        raise ValueError("points are coincident in x-y: the rotation about z is undetermined")
    return math.atan2(num, den)


def fit_planar(feg_points, wam_points) -> tuple[np.ndarray, np.ndarray]:
    """One-DOF least squares of 3.3.2 (eqs. 3.29-3.31): R = Rz(-theta), t from the centroids.

    Minimises eq. 3.29, sum (dx_i^2 + dy_i^2) over theta; N >= 2 pairs.
    """
    f, w = _pairs(feg_points, wam_points, 2)
    theta = planar_angle(f, w)
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # eq. 3.30's matrix, lifted to 3-D
    t = w.mean(axis=0) - R @ f.mean(axis=0)
    return R, t


def fit_rigid(feg_points, wam_points) -> tuple[np.ndarray, np.ndarray]:
    """Full least-squares rotation and translation (6.2.1): min sum |wam_i - R feg_i - t|^2.

    H = sum (feg_i - mean)(wam_i - mean)^T = U S V^T, R = V diag(1, 1, det(V U^T)) U^T
    (the guard keeps a proper rotation), t = mean(wam) - R mean(feg). N >= 3
    pairs, not collinear.
    """
    f, w = _pairs(feg_points, wam_points, 3)
    fc, wc = f.mean(axis=0), w.mean(axis=0)
    A, B = f - fc, w - wc
    H = A.T @ B
    U, S, Vt = np.linalg.svd(H)
    if S[1] <= 1e-9 * max(S[0], 1e-300):
        raise ValueError("points are collinear (or coincident): the rotation is undetermined")
    V = Vt.T
    sign = 1.0 if np.linalg.det(V @ U.T) > 0 else -1.0
    R = V @ np.diag([1.0, 1.0, sign]) @ U.T
    return R, wc - R @ fc


def fit_errors(R, t, feg_points, wam_points) -> tuple[float, float]:
    """(sum of squared errors, mean error) of |wam_i - (R feg_i + t)|, as reported in 3.3.2 (m^2, m)."""
    f, w = _pairs(feg_points, wam_points, 1)
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    if R.shape != (3, 3) or t.shape != (3,):
        raise ValueError(f"R must be 3 x 3 and t (3,), got {R.shape} and {t.shape}")
    e = np.linalg.norm(w - (f @ R.T + t), axis=1)
    return float(np.sum(e * e)), float(np.mean(e))
