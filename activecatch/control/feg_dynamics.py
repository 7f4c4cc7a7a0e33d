"""Rigid-body model of one Fast Eye Gimbal and its linear parameterisation
(thesis 3.1.1, 3.1.3, appendix A.1; eqs. 3.1-3.5, 3.11-3.15).

Geometry (``activecatch/models/feg.xml``, FEG frame of ``activecatch.config``)
------------------------------------------------------------------------------
* ``base``: fixed, ceiling mount, z up, gravity along -z.
* ``yoke`` (mass m1, inertia I1 about its centre of mass on the tilt axis):
  hinge ``tilt`` = q1 about +x (the baseline); positive looks up.
* ``camera`` (mass m2, centre of mass d along +y, the optical axis; inertia J
  about its centre of mass in the camera frame): hinge ``pan`` = q2 about the
  yoke's +z; positive turns the line of sight toward -x.

So ``R_base_camera = Rx(q1) Rz(q2)`` and the camera's centre of mass is at
``p_base_com2 = d (-sin q2, cos q2 cos q1, cos q2 sin q1)``.

Lagrange (A.1.2), with c = cos q2, s = sin q2, and J written as a symmetric
inertia *tensor* (off-diagonal elements J_xy = -int x y dm, etc.); the angular
velocity of the camera in its own frame is ``w = (q1' c, -q1' s, q2')``:

    T = 1/2 (I1_xx + arm1) q1'^2 + 1/2 arm2 q2'^2
        + 1/2 m2 d^2 (c^2 q1'^2 + q2'^2) + 1/2 w^T J w
    U = m2 g d sin(q1) cos(q2)

which gives H q'' + C q' + G = tau with

    H11 = a2 + a3 c^2 + 2 a1 c s          H12 = H21 = a4 s + a5 c
    H22 = a6
    C   = [[-c1 q2',  -c1 q1' + (a4 c - a5 s) q2'],
           [ c1 q1',   0                          ]],
    c1  = (1 - 2 c^2) a1 + a3 c s
    G   = a7 (cos q1 cos q2,  -sin q1 sin q2)

    a1 = -J_xy                 a2 = I1_xx + J_yy + arm1
    a3 = m2 d^2 + J_xx - J_yy  a4 = -J_yz      a5 = J_xz
    a6 = m2 d^2 + J_zz + arm2  a7 = m2 g d

C comes from the Christoffel symbols, so H' - 2C is skew-symmetric. The
armature (reflected rotor inertia, MuJoCo's ``armature``) adds to the diagonal
of H and so lands in a2 and a6. Friction adds ``D_s sgn(q') + D_v q'`` with
a8, a9 = D_s1, D_s2 (Coulomb) and a10, a11 = D_v1, D_v2 (viscous), as eq. 3.13.

Comparison with the thesis, term by term
----------------------------------------
* H and C (eqs. 3.2-3.3) have exactly the thesis's form and the parameters
  keep the thesis's order (eq. 3.15) when its camera-frame axes are read as
  (x_th, y_th, z_th) = (y, x, -z) of ours and its q2 as minus our pan (its J11
  is our J_yy, about the optical axis; J22 = J_xx, J33 = J_zz). The thesis's
  I22 "about y1" is our I1_xx, about the tilt axis. The products of inertia
  a1, a4, a5 match its J12, J13, J23 up to sign (which sign depends on whether
  its J_ij are tensor elements or products of inertia; it does not say). For
  our diagonal inertias a1 = a4 = a5 = 0, kept so the regressor has the
  thesis's 7 + 4 columns (the tests exercise them with a full inertia).
* Y of eq. 3.14 agrees column by column except Y23: the thesis prints
  cos q2 sin q2 (q1' qr1' + qr2''), but H22 does not depend on a3, so the
  qr2'' term cannot be there; what holds is Y23 = cos q2 sin q2 q1' qr1'.
* G: eq. 3.4 is the table mount. For the ceiling mount eq. 3.5 prints
  G = m2 g d (cos q1 cos q2, +sin q1 sin q2). That is not the gradient of any
  potential (dG1/dq2 = -cos q1 sin q2 but dG2/dq1 = +cos q1 sin q2), under any
  choice of the signs of q1 and q2, because U is even in q2 for a tilt-then-pan
  gimbal. What holds for our mount is the gradient of U above,
  G = m2 g d (cos q1 cos q2, -sin q1 sin q2): a raised, panned camera is pulled
  back toward pan = 0 (checked against MuJoCo in the tests).
* Friction (eq. 3.13) is written with the reference velocity, D_s sgn(qr') +
  D_v qr', so Y(q, q', q', q'') a is the inverse dynamics including friction.

Coulomb friction: ``sgn`` is exact by default; ``coulomb_eps > 0`` replaces it
with the smooth, monotone ``tanh(v / coulomb_eps)`` (monotone keeps the
friction mismatch dissipative in the Lyapunov argument of A.2.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from activecatch.checks import finite_vector

#: Number of parameters: 7 dynamic + 4 friction (3.1.3).
N_PARAMS = 11

#: Names of the entries of ``a``, in the thesis's order (eq. 3.15).
PARAM_NAMES = (
    "-J_xy",  # a1, thesis J12
    "I1_xx + J_yy + arm1",  # a2, thesis J11 + I22
    "m2 d^2 + J_xx - J_yy",  # a3, thesis m2 d^2 + J22 - J11
    "-J_yz",  # a4, thesis J13
    "J_xz",  # a5, thesis J23
    "m2 d^2 + J_zz + arm2",  # a6, thesis m2 d^2 + J33
    "m2 g d",  # a7
    "D_s1",  # a8, Coulomb, tilt
    "D_s2",  # a9, Coulomb, pan
    "D_v1",  # a10, viscous, tilt
    "D_v2",  # a11, viscous, pan
)

#: SI unit of each entry of ``a``.
PARAM_UNITS = ("kg m^2",) * 6 + ("N m", "N m", "N m", "N m s", "N m s")


def _sym3(x, name: str) -> np.ndarray:
    m = np.asarray(x, dtype=float)
    if m.shape == (3,):
        m = np.diag(m)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be a finite 3x3 tensor or 3 principal moments")
    if not np.allclose(m, m.T, rtol=0.0, atol=1e-12):
        raise ValueError(f"{name} must be symmetric")
    return m


@dataclass(frozen=True, eq=False)
class FegParams:
    """Physical parameters of one FEG (3.1.1), SI units.

    ``I1`` is the yoke's inertia about its centre of mass (on the tilt axis) in
    the yoke frame; ``J2`` the camera's inertia about its centre of mass in the
    camera frame; both accept a 3x3 tensor or 3 principal moments. ``d`` is the
    camera's centre-of-mass offset along its optical axis (+y). ``armature``,
    ``viscous`` (N m s/rad) and ``coulomb`` (N m) are per joint (tilt, pan).
    ``g`` is the magnitude of gravity, along -z of the base.
    """

    m1: float
    I1: np.ndarray
    m2: float
    d: float
    J2: np.ndarray
    armature: np.ndarray = field(default_factory=lambda: np.zeros(2))
    viscous: np.ndarray = field(default_factory=lambda: np.zeros(2))
    coulomb: np.ndarray = field(default_factory=lambda: np.zeros(2))
    g: float = 9.81

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "d", "g"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        if self.m1 < 0.0 or self.m2 < 0.0 or self.g < 0.0:
            raise ValueError("masses and g must be non-negative")
        object.__setattr__(self, "I1", _sym3(self.I1, "I1"))
        object.__setattr__(self, "J2", _sym3(self.J2, "J2"))
        for name in ("armature", "viscous", "coulomb"):
            v = finite_vector(getattr(self, name), 2, name)
            if np.any(v < 0.0):
                raise ValueError(f"{name} must be non-negative, got {v}")
            object.__setattr__(self, name, v)

    @classmethod
    def from_mjcf(cls, model: mujoco.MjModel, prefix: str = "") -> "FegParams":
        """Read the true parameters of the FEG named ``prefix`` (``""``,
        ``"feg1_"``, ``"feg2_"``) from a compiled MuJoCo model.

        Checks that the model has the geometry this module assumes (tilt about
        the yoke's x, pan about the camera's z, both axes through one point,
        the camera's centre of mass on its y axis, gravity along the base's -z)
        and raises ``ValueError`` otherwise.
        """
        def obj_id(kind, name):
            i = mujoco.mj_name2id(model, kind, prefix + name)
            if i < 0:
                raise ValueError(f"model has no {prefix + name!r}")
            return i

        b_yoke = obj_id(mujoco.mjtObj.mjOBJ_BODY, "yoke")
        b_cam = obj_id(mujoco.mjtObj.mjOBJ_BODY, "camera")
        j_tilt = obj_id(mujoco.mjtObj.mjOBJ_JOINT, "tilt")
        j_pan = obj_id(mujoco.mjtObj.mjOBJ_JOINT, "pan")
        if model.body_parentid[b_cam] != b_yoke:
            raise ValueError(f"{prefix}camera must be a child of {prefix}yoke")
        b_base = int(model.body_parentid[b_yoke])
        tol = 1e-9
        for b in (b_yoke, b_cam):
            if np.linalg.norm(model.body_pos[b]) > tol or np.linalg.norm(model.body_quat[b] - [1, 0, 0, 0]) > tol:
                raise ValueError("yoke and camera frames must coincide with their parents' at q = 0")
        for j, axis in ((j_tilt, (1, 0, 0)), (j_pan, (0, 0, 1))):
            if np.linalg.norm(model.jnt_pos[j]) > tol or np.linalg.norm(model.jnt_axis[j] - axis) > tol:
                raise ValueError("tilt must be about the yoke's x and pan about the camera's z, through the origin")
        ipos1, ipos2 = model.body_ipos[b_yoke], model.body_ipos[b_cam]
        if abs(ipos1[1]) > tol or abs(ipos1[2]) > tol:
            raise ValueError("the yoke's centre of mass must lie on the tilt axis")
        if abs(ipos2[0]) > tol or abs(ipos2[2]) > tol:
            raise ValueError("the camera's centre of mass must lie on its optical (y) axis")

        # Gravity in the base frame (static bodies: kinematics at qpos0).
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        R_world_base = data.xmat[b_base].reshape(3, 3)
        g_base = R_world_base.T @ model.opt.gravity
        g = float(np.linalg.norm(g_base))
        if g > 0.0 and np.linalg.norm(g_base / g - [0.0, 0.0, -1.0]) > 1e-9:
            raise ValueError("gravity must be along -z of the FEG base (ceiling mount)")

        def tensor(b):
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, model.body_iquat[b])
            R = R.reshape(3, 3)
            return R @ np.diag(model.body_inertia[b]) @ R.T

        dofs = [model.jnt_dofadr[j_tilt], model.jnt_dofadr[j_pan]]
        return cls(
            m1=float(model.body_mass[b_yoke]),
            I1=tensor(b_yoke),
            m2=float(model.body_mass[b_cam]),
            d=float(ipos2[1]),
            J2=tensor(b_cam),
            armature=model.dof_armature[dofs].copy(),
            viscous=model.dof_damping[dofs].copy(),
            coulomb=model.dof_frictionloss[dofs].copy(),
            g=g,
        )


def parameter_vector(p: FegParams) -> np.ndarray:
    """The 11 parameters ``a`` of eq. 3.15 (in the thesis's order) from the
    physical parameters; see the module docstring for the definitions."""
    J = p.J2
    md2 = p.m2 * p.d * p.d
    return np.array(
        [
            -J[0, 1],
            p.I1[0, 0] + J[1, 1] + p.armature[0],
            md2 + J[0, 0] - J[1, 1],
            -J[1, 2],
            J[0, 2],
            md2 + J[2, 2] + p.armature[1],
            p.m2 * p.g * p.d,
            p.coulomb[0],
            p.coulomb[1],
            p.viscous[0],
            p.viscous[1],
        ]
    )


def _sgn(v: float, eps: float) -> float:
    if eps > 0.0:
        return math.tanh(v / eps)
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def regressor(q, qd, qd_r, qdd_r, coulomb_eps: float = 0.0, out: np.ndarray | None = None) -> np.ndarray:
    """Y(q, q', qr', qr'') of eqs. 3.13-3.14 for the ceiling mount, 2 x 11, with

        Y a = H(q) qr'' + C(q, q') qr' + G(q) + D_s sgn(qr') + D_v qr'.

    ``out`` (a 2 x 11 array) is overwritten and returned when given (no
    allocation in a 2 kHz loop). Inputs are not validated here (hot path).
    """
    q1, q2 = float(q[0]), float(q[1])
    qd1, qd2 = float(qd[0]), float(qd[1])
    r1, r2 = float(qd_r[0]), float(qd_r[1])
    a1_, a2_ = float(qdd_r[0]), float(qdd_r[1])
    c, s = math.cos(q2), math.sin(q2)
    cs = c * s
    k = 1.0 - 2.0 * c * c
    mix = qd2 * r1 + qd1 * r2
    rows = (
        (2.0 * cs * a1_ - k * mix, a1_, c * c * a1_ - cs * mix, s * a2_ + c * qd2 * r2, c * a2_ - s * qd2 * r2,
         0.0, math.cos(q1) * c, _sgn(r1, coulomb_eps), 0.0, r1, 0.0),
        (k * qd1 * r1, 0.0, cs * qd1 * r1, s * a1_, c * a1_, a2_, -math.sin(q1) * s, 0.0, _sgn(r2, coulomb_eps), 0.0, r2),
    )
    if out is None:
        return np.array(rows)
    Y = out
    Y[:] = rows  # one assignment: a fifth cheaper than zeroing and setting 16 entries
    return Y


def mass_matrix(q, a) -> np.ndarray:
    """H(q) of eq. 3.2 (with armature) from the parameter vector ``a``."""
    c, s = math.cos(q[1]), math.sin(q[1])
    h11 = a[1] + a[2] * c * c + 2.0 * a[0] * c * s
    h12 = a[3] * s + a[4] * c
    return np.array([[h11, h12], [h12, a[5]]])


def mass_matrix_dot(q, qd, a) -> np.ndarray:
    """dH/dt along (q, q'): H depends on q2 only."""
    c, s = math.cos(q[1]), math.sin(q[1])
    dh11 = (-2.0 * a[2] * c * s + 2.0 * a[0] * (c * c - s * s)) * qd[1]
    dh12 = (a[3] * c - a[4] * s) * qd[1]
    return np.array([[dh11, dh12], [dh12, 0.0]])


def coriolis_matrix(q, qd, a) -> np.ndarray:
    """C(q, q') of eq. 3.3 from the Christoffel symbols (H' - 2C skew)."""
    c, s = math.cos(q[1]), math.sin(q[1])
    c1 = (1.0 - 2.0 * c * c) * a[0] + a[2] * c * s
    e = a[3] * c - a[4] * s
    return np.array([[-c1 * qd[1], -c1 * qd[0] + e * qd[1]], [c1 * qd[0], 0.0]])


def gravity_vector(q, a) -> np.ndarray:
    """G(q) for the ceiling mount: the gradient of U = m2 g d sin q1 cos q2
    (eq. 3.5 with the sign of G2 corrected; see the module docstring)."""
    return a[6] * np.array([math.cos(q[0]) * math.cos(q[1]), -math.sin(q[0]) * math.sin(q[1])])


def friction_torque(qd, a, coulomb_eps: float = 0.0) -> np.ndarray:
    """D_s sgn(q') + D_v q' (eq. 3.13): the torque friction opposes."""
    return np.array(
        [
            a[7] * _sgn(qd[0], coulomb_eps) + a[9] * qd[0],
            a[8] * _sgn(qd[1], coulomb_eps) + a[10] * qd[1],
        ]
    )


def potential_energy(q, a) -> float:
    """U(q) = m2 g d sin q1 cos q2, zero with the camera level."""
    return float(a[6] * math.sin(q[0]) * math.cos(q[1]))


def inverse_dynamics(q, qd, qdd, a, coulomb_eps: float = 0.0) -> np.ndarray:
    """tau = H q'' + C q' + G + friction(q') (eq. 3.1 with eq. 3.13's friction)."""
    qd = np.asarray(qd, dtype=float)
    return (
        mass_matrix(q, a) @ np.asarray(qdd, dtype=float)
        + coriolis_matrix(q, qd, a) @ qd
        + gravity_vector(q, a)
        + friction_torque(qd, a, coulomb_eps)
    )


def forward_dynamics(q, qd, tau, a, coulomb_eps: float = 0.0) -> np.ndarray:
    """q'' = H^-1 (tau - C q' - G - friction(q')): the nominal plant of A.2.1."""
    qd = np.asarray(qd, dtype=float)
    rhs = np.asarray(tau, dtype=float) - coriolis_matrix(q, qd, a) @ qd - gravity_vector(q, a) - friction_torque(qd, a, coulomb_eps)
    return np.linalg.solve(mass_matrix(q, a), rhs)
