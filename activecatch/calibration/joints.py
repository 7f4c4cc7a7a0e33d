"""Cross calibration that also estimates the eyes' joint errors (3.2.4, 3.3.2; not in the thesis).

The thesis's cross calibration (eqs. 3.29-3.31, ``fit.fit_planar``) fits only the FEG frame's
pose; the eyes' own errors, a zero error and a gear-ratio error per joint (3.2.4, the encoder
model of ``sim.feg_errors``: q_true = z + (1 + g) q_reported), stay in every triangulated point.
A common tilt zero error of both eyes, for one, turns the whole FEG frame about the baseline,
which the planar fit's rotation about z cannot absorb.

:func:`fit_planar_with_joints` fits the same ball-at-WAM-points data with the joint errors as
further unknowns: R = Rz(-theta) and t as eq. 3.30, and z, g (4 each), by nonlinear least squares
on the WAM-frame residuals R p_feg(q_i) + t - p_wam_i, each divided by ``point_sd``. The joint
errors have zero-mean Gaussian priors (``zero_sd``: homing repeats to 0.003 rad, 3.2.1;
``gain_sd``: the ratio errors' scale), which keep the combinations the points do not separate
(a common pan zero against theta, gains over a small range of tilt) at zero. The start is the
planar fit with no joint errors.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from activecatch.calibration.fit import fit_planar


@dataclass(frozen=True)
class JointCorrection:
    """Estimated joint errors of the eyes (order: camera 1 tilt, pan, camera 2 tilt, pan)."""

    zero: np.ndarray = field(default_factory=lambda: np.zeros(4))  # rad
    gain: np.ndarray = field(default_factory=lambda: np.zeros(4))  # ratio error g, fraction

    def __post_init__(self) -> None:
        for name in ("zero", "gain"):
            a = np.array(getattr(self, name), dtype=float).reshape(-1)
            if a.shape != (4,) or not np.all(np.isfinite(a)):
                raise ValueError(f"JointCorrection.{name} must be 4 finite numbers")
            object.__setattr__(self, name, a)
        if np.any(self.gain <= -1.0):
            raise ValueError("JointCorrection.gain must be > -1")

    def true_from_reported(self, q_reported) -> np.ndarray:
        """q = z + (1 + g) q_reported, the joint angles the geometry needs (rad)."""
        return self.zero + (1.0 + self.gain) * np.asarray(q_reported, float)

    def reported_from_true(self, q) -> np.ndarray:
        """The inverse: what the encoders report at joint angles ``q`` (rad)."""
        return (np.asarray(q, float) - self.zero) / (1.0 + self.gain)


def _rz_planar(theta: float) -> np.ndarray:
    """Eq. 3.30's matrix [[c, s], [-s, c]] lifted to 3-D (``fit.fit_planar``'s R)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def fit_planar_with_joints(
    q_reported,
    wam_points,
    triangulate: Callable[[np.ndarray], np.ndarray | None],
    *,
    point_sd: float = 0.005,
    zero_sd: float = 0.003,
    gain_sd: float = 0.002,
) -> tuple[np.ndarray, np.ndarray, JointCorrection]:
    """(R_wam_feg, p_wam_feg, JointCorrection) from the eyes' reported joint angles ``q_reported``
    (N x 4, rad) centred on the ball at ``wam_points`` (N x 3, m, WAM frame), N >= 4.

    ``triangulate(q)`` gives the FEG-frame point (3,) of joint angles q (4,), or None where
    the rays do not meet; such points are left out. Standard deviations: ``point_sd`` (m) of
    the residuals, ``zero_sd`` (rad) and ``gain_sd`` of the joint errors' priors.
    """
    q = np.asarray(q_reported, dtype=float)
    w = np.asarray(wam_points, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4 or w.shape != (q.shape[0], 3):
        raise ValueError(f"q_reported must be N x 4 and wam_points N x 3, got {q.shape} and {w.shape}")
    if q.shape[0] < 4:
        raise ValueError(f"need at least 4 points, got {q.shape[0]}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(w))):
        raise ValueError("joint angles and points must be finite")
    for name, v in (("point_sd", point_sd), ("zero_sd", zero_sd), ("gain_sd", gain_sd)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name} must be > 0, got {v!r}")

    p0 = [triangulate(qi) for qi in q]
    ok = np.array([p is not None for p in p0])
    if ok.sum() < 4:
        raise ValueError("fewer than 4 of the points triangulate")
    R0, t0 = fit_planar(np.array([p for p in p0 if p is not None]), w[ok])
    theta0 = math.atan2(R0[0, 1], R0[0, 0])
    q_ok, w_ok = q[ok], w[ok]
    n = len(q_ok)
    miss = np.full(3, 1.0)  # a point whose rays stop meeting mid-fit: a 1 m residual
    h = 1e-7  # rad, the finite-difference step of the triangulation's joint derivatives

    def points(x: np.ndarray) -> list[np.ndarray | None]:
        corr = JointCorrection(x[4:8], x[8:12])
        return [triangulate(corr.true_from_reported(qi)) for qi in q_ok]

    def residuals(x: np.ndarray) -> np.ndarray:
        R, t = _rz_planar(x[0]), x[1:4]
        out = [miss if p is None else (R @ p + t - wi) / point_sd for p, wi in zip(points(x), w_ok)]
        out.append(x[4:8] / zero_sd)
        out.append(x[8:12] / gain_sd)
        return np.concatenate(out)

    def jacobian(x: np.ndarray) -> np.ndarray:
        """Analytic in theta and t; in z and g through each point's d p_feg / d q (forward
        differences, 4 triangulations a point), with dq/dz = I and dq/dg = diag(q_reported)."""
        R, th = _rz_planar(x[0]), x[0]
        dR = np.array([[-math.sin(th), math.cos(th), 0.0], [-math.cos(th), -math.sin(th), 0.0], [0.0, 0.0, 0.0]])
        corr = JointCorrection(x[4:8], x[8:12])
        J = np.zeros((3 * n + 8, 12))
        for i, qi in enumerate(q_ok):
            qt = corr.true_from_reported(qi)
            p = triangulate(qt)
            rows = slice(3 * i, 3 * i + 3)
            if p is None:
                continue
            J[rows, 0] = dR @ p / point_sd
            J[rows, 1:4] = np.eye(3) / point_sd
            for j in range(4):
                dq = np.zeros(4)
                dq[j] = h
                p_j = triangulate(qt + dq)
                if p_j is None:
                    continue
                dp = R @ (p_j - p) / (h * point_sd)
                J[rows, 4 + j] = dp
                J[rows, 8 + j] = dp * qi[j]
        J[3 * n : 3 * n + 4, 4:8] = np.eye(4) / zero_sd
        J[3 * n + 4 :, 8:12] = np.eye(4) / gain_sd
        return J

    x0 = np.concatenate([[theta0], t0, np.zeros(8)])
    sol = least_squares(residuals, x0, jac=jacobian, xtol=1e-12, ftol=1e-12)
    x = sol.x
    return _rz_planar(x[0]), x[1:4].copy(), JointCorrection(x[4:8], x[8:12])
