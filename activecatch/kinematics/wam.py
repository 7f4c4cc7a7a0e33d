"""Forward kinematics of the 4-joint WAM from the standard-DH Table B.1.

Joint values are the DH angles theta_i with no offsets; q = 0 points the arm
straight up. The end point lies h17 = 0.46196 m along z of frame 4 (B.2).
All positions are in the WAM base frame (DH frame 0), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DHLink:
    """One standard-DH row: T = Rz(theta) Tz(d) Tx(a) Rx(alpha)."""

    d: float
    a: float
    alpha: float


#: Table B.1 (Appendix B.2), SI units.
WAM_DH: tuple[DHLink, ...] = (
    DHLink(d=0.0, a=0.0, alpha=+np.pi / 2),
    DHLink(d=0.0, a=0.0, alpha=-np.pi / 2),
    DHLink(d=0.5588, a=0.04064, alpha=+np.pi / 2),  # h3, a3
    DHLink(d=0.0, a=-0.02794, alpha=-np.pi / 2),  # a17
)
#: Distance of the end point along z of frame 4 (B.2).
H17 = 0.46196


def dh_transform(theta: float, link: DHLink) -> np.ndarray:
    """4x4 homogeneous transform of one standard-DH link."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(link.alpha), np.sin(link.alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, link.a * ct],
            [st, ct * ca, -ct * sa, link.a * st],
            [0.0, sa, ca, link.d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def frames(q: np.ndarray) -> list[np.ndarray]:
    """Transforms T_0i of frames 0..4 in the WAM base frame."""
    q = np.asarray(q, dtype=float)
    if q.shape != (4,):
        raise ValueError(f"WAM joint vector must have shape (4,), got {q.shape}")
    T = np.eye(4)
    out = [T]
    for theta, link in zip(q, WAM_DH):
        T = T @ dh_transform(theta, link)
        out.append(T)
    return out


def endpoint_pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position p_wam (3,) and rotation R_wam_ee (3x3) of the end point.

    The end-effector frame is frame 4 moved h17 along its z axis; its rotation
    is that of frame 4 (ERRATA: B.12 is garbled, so it comes from Table B.1).
    """
    T04 = frames(q)[-1]
    p = T04[:3, 3] + H17 * T04[:3, 2]
    return p, T04[:3, :3].copy()


def endpoint(q: np.ndarray) -> np.ndarray:
    """End point position in the WAM base frame (m). Recent answers are kept: while
    the arm waits its quantised encoders read the same few joint vectors tick after
    tick (the arm's log asks at 200 Hz)."""
    key = np.asarray(q, dtype=float).tobytes()
    p = _ENDPOINTS.get(key)
    if p is not None:
        return p.copy()
    p = endpoint_pose(q)[0]
    if len(_ENDPOINTS) >= 16:
        _ENDPOINTS.clear()
    _ENDPOINTS[key] = p.copy()
    return p


_ENDPOINTS: dict[bytes, np.ndarray] = {}


def endpoint_jacobian(q: np.ndarray) -> np.ndarray:
    """3x4 positional Jacobian d p / d q of the end point (analytic, from the
    frame axes: column i is z_{i-1} x (p - o_{i-1}))."""
    Ts = frames(q)
    p = Ts[-1][:3, 3] + H17 * Ts[-1][:3, 2]
    J = np.empty((3, 4))
    for i in range(4):
        z = Ts[i][:3, 2]
        o = Ts[i][:3, 3]
        J[:, i] = np.cross(z, p - o)
    return J
