"""Tests of the eye subsystem's plumbing (behaviours/eyes.py) against the arithmetic it replaces."""

from __future__ import annotations

import numpy as np

from activecatch.behaviours.eyes import aim_path_in_joint_space
from activecatch.geometry import stereo
from activecatch.geometry.gimbal import sight_direction


def test_aim_path_in_joint_space_is_the_matmul_arithmetic_bit_for_bit():
    """fn(t) (np.dot products) against R^T @ (...) and stereo.joint_motion, on random ball paths."""
    rng = np.random.default_rng(8)
    valid = 0
    for _ in range(100):
        angles = rng.normal(0, 0.4, 3)
        c, s = np.cos(angles), np.sin(angles)
        Rz = np.array([[c[0], -s[0], 0], [s[0], c[0], 0], [0, 0, 1]])
        Rx = np.array([[1, 0, 0], [0, c[1], -s[1]], [0, s[1], c[1]]])
        R, p0 = Rz @ Rx, rng.normal(0, 0.5, 3)
        # a ball ~2 m along the eyes' line of sight, in the frame of R
        p_feg0 = 2.0 * np.asarray(sight_direction(rng.normal(0, 0.2), rng.normal(0, 0.2)))
        start, vel = p0 + R @ p_feg0, rng.normal(0, 2, 3)

        def path(t, start=start, vel=vel):
            g = np.array([0.0, 0.0, -9.81])
            return start + vel * t + 0.5 * g * t * t, vel + g * t

        t = float(rng.uniform(0, 0.2))
        p, v = path(t)
        a = (path(t + 1e-3)[1] - v) / 1e-3
        m = stereo.joint_motion(R.T @ (p - p0), R.T @ v, R.T @ a)
        if not m.valid:
            continue
        valid += 1
        q, qd, qdd = aim_path_in_joint_space(path, R, p0)(t)
        assert q.tobytes() == m.q.tobytes() and qd.tobytes() == m.qd.tobytes() and qdd.tobytes() == m.qdd.tobytes()
    assert valid > 50
