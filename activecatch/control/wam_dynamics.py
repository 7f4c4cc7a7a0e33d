"""Rigid-body model of the 4-joint WAM with the Talon (and an optional held
ball) and its linear parameterisation for adaptive control (thesis 2.1.1,
4.1.2, A.1-A.2; Niemeyer & Slotine 1988/1991; Slotine & Li 1991 ch. 9).

Model
-----
Four revolute links on the standard-DH frames of Table B.1
(``activecatch.kinematics.wam``): joint i turns about z_{i-1}, link i is
rigidly attached to DH frame i. Each link carries the standard 10 inertial
parameters, expressed in its own DH frame:

    pi_i = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz)

with c the centre of mass and I the inertia *tensor* about the frame origin
(off-diagonals are tensor elements, I_xy = -int x y dm). The Talon bodies are
lumped into link 4 at a given forearm/finger pose (the arm controller treats
the hand as rigid, 2.1.3). Each joint adds an armature (reflected rotor
inertia, on the diagonal of H), viscous friction F_v and Coulomb friction F_c:

    tau = H(q) q'' + C(q, q') q' + G(q) + F_v q' + F_c sgn(q')

``PARAM_NAMES`` orders the 52 parameters: 4 x 10 inertial, then armature,
viscous and Coulomb friction per joint.

The Slotine-Li form (eq. 3.11, 3.13)
------------------------------------
``slotine_li_torque(q, q', qr', qr'')`` = H qr'' + C(q, q') qr' + G
+ F_v qr' + F_c sgn(qr') = Y(q, q', qr', qr'') a, with the C whose H' - 2C
is skew-symmetric (A.2.1). It is the recursive Newton-Euler algorithm in
spatial (Plucker) coordinates with the reference motion inside:

    v_i   = v_{i-1} + s_i q'_i                         (actual velocity)
    vr_i  = vr_{i-1} + s_i qr'_i                       (reference velocity)
    ar_i  = ar_{i-1} + s_i qr''_i + (v_i x s_i) qr'_i  (ar_0 = -g)
    f_i   = M_i ar_i + v_i x* (M_i vr_i)
    tau_j = s_j . sum_{i >= j} f_i

With J_i the Jacobian of link i, ar_i = J_i qr'' + J_i' qr' - g, so this
is C qr' with C = sum J_i^T (M_i J_i' + v_i x* M_i J_i), and
C + C^T = sum (J_i'^T M J_i + J_i^T M J_i' + J_i^T (v x* M - M v x) J_i) = H'
(the rate of a spatial inertia in fixed axes is v x* M - M v x): H' - 2C is
skew. With qr = q it is the ordinary inverse dynamics.

Everything is computed in the WAM base frame (DH frame 0) in one vectorised
pass over the four links: forward kinematics, the joint axes s_j, the
velocity sums (cumulative sums), then each link's quantities turned into its
own frame, where its parameters are constant. The backward force recursion
of Newton-Euler is replaced by its closed form tau_j = sum_{i >= j} s_j . f_i,
one contraction with the body Jacobians.

Regressor and base parameters
-----------------------------
``regressor`` gives the 4 x 52 matrix Y with Y a = ``slotine_li_torque`` for
the full parameter vector a = ``WamParams.vector()``. Not all 52 columns are
independent (link 1 only turns about one axis, links 1-2 share the shoulder
point, armature 1 adds to link 1's inertia about z0, ...). ``BASE`` holds the
base parameters (Gautier & Khalil's minimal set, found numerically): the
independent columns ``BASE.columns`` and the map ``BASE.beta`` with
Y = Y[:, columns] beta, so a_base = beta a and Y a = Y_base a_base.

Units: SI (kg, kg m, kg m^2, N m s/rad, N m); positions in the WAM base frame.
Gravity is a parameter (a vector in the WAM frame; the base is yawed in the
world but not tilted, so it is (0, 0, -9.81) m/s^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

from activecatch.checks import finite_vector
from activecatch.config import GRAVITY
from activecatch.kinematics.wam import H17, WAM_DH

#: Number of arm joints.
N_JOINTS = 4
#: Inertial parameters per link.
N_LINK = 10
#: Size of the full parameter vector: 4 x 10 inertial + armature + viscous + Coulomb.
N_PARAMS = 4 * N_LINK + 3 * N_JOINTS
#: Names of one link's inertial parameters, in the order of ``pi_i``.
LINK_PARAM_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
#: Names of the 52 entries of the full parameter vector.
PARAM_NAMES = (
    tuple(f"{n}_{i + 1}" for i in range(N_JOINTS) for n in LINK_PARAM_NAMES)
    + tuple(f"armature_{i + 1}" for i in range(N_JOINTS))
    + tuple(f"viscous_{i + 1}" for i in range(N_JOINTS))
    + tuple(f"coulomb_{i + 1}" for i in range(N_JOINTS))
)
#: Column offsets of the joint-wise blocks of the full vector.
ARMATURE0, VISCOUS0, COULOMB0 = 40, 44, 48

#: The twin's arm model, loaded standalone by ``WamParams.from_mjcf`` callers.
WAM_XML = Path(__file__).resolve().parents[1] / "models" / "wam.xml"
#: Talon joints (forearm, finger 1, finger 2) lumped into link 4 by default:
#: the open hand of a catch (fingers ~70 deg open, 2.1.3).
TALON_OPEN_Q = (0.0, math.radians(70.0), math.radians(70.0))
TALON_JOINTS = ("talon_forearm", "talon_finger1", "talon_finger2")
WAM_JOINTS = ("wam_j1", "wam_j2", "wam_j3", "wam_j4")
#: Gravity in the WAM base frame (m/s^2).
GRAVITY_WAM = np.array((0.0, 0.0, -GRAVITY))
GRAVITY_WAM.flags.writeable = False
#: Point where a held ball sits: the grasp centre = the WAM end point, h17
#: along z of DH frame 4 (B.2, talon.xml).
GRASP_CENTRE_4 = (0.0, 0.0, H17)

# --------------------------------------------------------------------------
# Constants of Table B.1 and small linear-algebra helpers
# --------------------------------------------------------------------------


def _clean(x: float) -> float:
    return 0.0 if abs(x) < 1e-12 else float(x)


_D = np.array([lk.d for lk in WAM_DH])
_A = np.array([lk.a for lk in WAM_DH])
_CA = np.array([_clean(math.cos(lk.alpha)) for lk in WAM_DH])
_SA = np.array([_clean(math.sin(lk.alpha)) for lk in WAM_DH])
# Homogeneous DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha) of link i as
# ([cos theta, sin theta, 1] @ _CSK[i]).reshape(4, 4)
_CSK = np.zeros((4, 3, 4, 4))
_CSK[:, 0, 0, 0], _CSK[:, 0, 1, 1], _CSK[:, 0, 1, 2], _CSK[:, 0, 0, 3] = 1.0, _CA, -_SA, _A
_CSK[:, 1, 0, 1], _CSK[:, 1, 0, 2], _CSK[:, 1, 1, 0], _CSK[:, 1, 1, 3] = -_CA, _SA, 1.0, _A
_CSK[:, 2, 2, 1], _CSK[:, 2, 2, 2], _CSK[:, 2, 2, 3], _CSK[:, 2, 3, 3] = _SA, _CA, _D, 1.0
_CSK = _CSK.reshape(4, 3, 16)
_QMUL = np.array([1.0, 1.0, 0.0])
_PHASE = np.array([0.0, -0.5 * math.pi, 0.0])  # cos(q - pi/2) = sin q, cos 0 = 1

# skew(x) = x @ _EPS_SKEW reshaped to 3x3: [x]_ab = -eps_abc x_c
_EPS = np.zeros((3, 3, 3))
for _a, _b, _c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_a, _b, _c], _EPS[_a, _c, _b] = 1.0, -1.0
_EPS_SKEW = -np.transpose(_EPS, (2, 0, 1)).reshape(3, 9)
# L(x) (3x6) with I x = L(x) (Ixx, Ixy, Ixz, Iyy, Iyz, Izz): L = x @ _L_MAP
_L_MAP = np.zeros((3, 3, 6))
for _k, (_r, _cc) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
    _L_MAP[_cc, _r, _k] = 1.0
    _L_MAP[_r, _cc, _k] = 1.0
_L_MAP = _L_MAP.reshape(3, 18)
# joint j moves link i iff j <= i: mask of the body Jacobians (link, joint, 1)
_TRI4 = np.tril(np.ones((4, 4)))
_TRIL = _TRI4[:, :, None]
_EYE3 = np.eye(3)
_EYE4 = np.eye(4)
_IDX4 = np.arange(4)


def _skew(x: np.ndarray) -> np.ndarray:
    """[x]x for stacked 3-vectors (..., 3) -> (..., 3, 3)."""
    return (x @ _EPS_SKEW).reshape(x.shape[:-1] + (3, 3))


def _sym(m: np.ndarray, name: str) -> np.ndarray:
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be a finite 3x3 tensor")
    if not np.allclose(m, m.T, rtol=0.0, atol=1e-12):
        raise ValueError(f"{name} must be symmetric")
    return 0.5 * (m + m.T)


def _spatial_cross(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Motion cross product v x m = (w x m_w, w x m_v + v x m_w) for stacked
    6-vectors (n, 6) (reference form, used to build ``_CRM``)."""
    w, lv = v[:, :3], v[:, 3:]
    return np.concatenate((np.cross(w, m[:, :3]), np.cross(w, m[:, 3:]) + np.cross(lv, m[:, :3])), axis=1)


# v x m is bilinear: = (v outer m).reshape(36) @ _CRM
_CRM = np.array([_spatial_cross(np.eye(6)[[a]], np.eye(6)[[b]])[0] for a in range(6) for b in range(6)])


def frames(q) -> np.ndarray:
    """Homogeneous transforms T_0i (5, 4, 4) of DH frames 0..4 in the WAM base
    frame (Table B.1; the same as ``kinematics.wam.frames``, vectorised).
    Inputs are not validated (hot path)."""
    q = np.asarray(q, dtype=float)
    cs1 = np.cos(q[:, None] * _QMUL + _PHASE)
    Ai = (cs1[:, None, :] @ _CSK).reshape(4, 4, 4)
    T = np.empty((5, 4, 4))
    T[0] = _EYE4
    T[1] = Ai[0]
    np.matmul(T[1], Ai[1], out=T[2])
    np.matmul(T[2], Ai[2], out=T[3])
    np.matmul(T[3], Ai[3], out=T[4])
    return T


def forward_kinematics(q) -> tuple[np.ndarray, np.ndarray]:
    """Rotations R_0i (5, 3, 3) and origins o_i (5, 3) of DH frames 0..4."""
    T = frames(q)
    return T[:, :3, :3], T[:, :3, 3]


def endpoint_jacobian_from_frames(T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """End point p (h17 along z4, B.2), its 3x4 Jacobian J and the joint axes
    S (4, 6) = (z_j, o_j x z_j) (Plucker, base origin) from ``frames(q)``.
    Column j of J is s_jv + s_jw x p = z_j x (p - o_j)."""
    p = T[4, :3, 3] + H17 * T[4, :3, 2]
    S = np.empty((4, 6))
    S[:, :3] = T[:4, :3, 2]
    S[:, 3:] = (_skew(T[:4, :3, 3].copy()) @ T[:4, :3, :3])[:, :, 2]
    # rows w x p = w @ [p]
    return p, (S[:, 3:] + S[:, :3] @ _skew(p)).T, S


def endpoint_jacobian_rate(S: np.ndarray, p: np.ndarray, J: np.ndarray, qd) -> np.ndarray:
    """J' (3x4) along q' from the joint axes, end point and Jacobian of
    ``endpoint_jacobian_from_frames``: column j's rate is
    sd_jv + sd_jw x p + z_j x p' with sd_j = v_j x s_j, v_j the spatial
    velocity of the link carrying axis j."""
    qd = np.asarray(qd, dtype=float)
    V = _TRI4 @ (S * qd[:, None])
    Sd = (V[:, :, None] * S[:, None, :]).reshape(4, 36) @ _CRM
    return (Sd[:, 3:] + Sd[:, :3] @ _skew(p) + S[:, :3] @ _skew(J @ qd)).T


def endpoint_state(q, qd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """End point p, Jacobian J and its rate J' along q' in the WAM base frame
    (end-point acceleration J q'' + J' q'). Inputs are not validated."""
    p, J, S = endpoint_jacobian_from_frames(frames(q))
    return p, J, endpoint_jacobian_rate(S, p, J, qd)


# --------------------------------------------------------------------------
# Physical parameters
# --------------------------------------------------------------------------


def link_vector(mass: float, first_moment, inertia) -> np.ndarray:
    """pi_i = (m, m c, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz) of one link."""
    h = np.asarray(first_moment, dtype=float)
    I = np.asarray(inertia, dtype=float)
    return np.array([mass, h[0], h[1], h[2], I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2]])


def point_mass_vector(mass: float, pos, radius: float = 0.0) -> np.ndarray:
    """pi of a solid sphere (radius 0: a point) of ``mass`` centred at ``pos``
    in a link frame: first moment m p, inertia about the frame origin
    (2/5 m r^2 + m |p|^2) 1 - m p p^T (parallel axes)."""
    p = np.asarray(pos, dtype=float)
    I = (0.4 * mass * radius * radius + mass * (p @ p)) * _EYE3 - mass * np.outer(p, p)
    return link_vector(mass, mass * p, I)


@dataclass(frozen=True, eq=False)
class WamParams:
    """Physical parameters of the arm (+ lumped Talon and payload), SI units.

    ``mass`` (4,), ``first_moment`` (4, 3) = m c and ``inertia`` (4, 3, 3)
    about the origin of DH frame i, in its axes; ``armature``, ``viscous``
    (N m s/rad) and ``coulomb`` (N m) per joint; ``gravity`` (3,) in the WAM
    base frame.
    """

    mass: np.ndarray
    first_moment: np.ndarray
    inertia: np.ndarray
    armature: np.ndarray = field(default_factory=lambda: np.zeros(4))
    viscous: np.ndarray = field(default_factory=lambda: np.zeros(4))
    coulomb: np.ndarray = field(default_factory=lambda: np.zeros(4))
    gravity: np.ndarray = field(default_factory=lambda: GRAVITY_WAM.copy())

    def __post_init__(self) -> None:
        m = finite_vector(self.mass, 4, "mass")
        if np.any(m < 0.0):
            raise ValueError(f"link masses must be non-negative, got {m}")
        h = np.asarray(self.first_moment, dtype=float)
        I = np.asarray(self.inertia, dtype=float)
        if h.shape != (4, 3) or not np.all(np.isfinite(h)):
            raise ValueError("first_moment must be a finite (4, 3) array")
        if I.shape != (4, 3, 3):
            raise ValueError("inertia must be a (4, 3, 3) array")
        I = np.array([_sym(I[i], f"inertia[{i}]") for i in range(4)])
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "first_moment", h.copy())
        object.__setattr__(self, "inertia", I)
        for name in ("armature", "viscous", "coulomb"):
            v = finite_vector(getattr(self, name), 4, name)
            if np.any(v < 0.0):
                raise ValueError(f"{name} must be non-negative, got {v}")
            object.__setattr__(self, name, v.copy())
        object.__setattr__(self, "gravity", finite_vector(self.gravity, 3, "gravity").copy())

    def vector(self) -> np.ndarray:
        """The full 52-parameter vector a (order of ``PARAM_NAMES``)."""
        links = [link_vector(self.mass[i], self.first_moment[i], self.inertia[i]) for i in range(4)]
        return np.concatenate(links + [self.armature, self.viscous, self.coulomb])

    def with_payload(self, mass: float, radius: float = 0.0, pos_4=GRASP_CENTRE_4) -> "WamParams":
        """These parameters with a solid sphere (a held ball) of ``mass`` and
        ``radius`` centred at ``pos_4`` in DH frame 4 (default the grasp
        centre) added to link 4."""
        if not (math.isfinite(mass) and mass >= 0.0 and math.isfinite(radius) and radius >= 0.0):
            raise ValueError("payload mass and radius must be finite and non-negative")
        pi = point_mass_vector(mass, finite_vector(pos_4, 3, "pos_4"), radius)
        m, h, I = self.mass.copy(), self.first_moment.copy(), self.inertia.copy()
        m[3] += pi[0]
        h[3] += pi[1:4]
        I[3] += _inertia_from(pi[4:])
        return replace(self, mass=m, first_moment=h, inertia=I)

    @classmethod
    def from_mjcf(cls, model: mujoco.MjModel, talon_q=TALON_OPEN_Q, with_friction: bool = True) -> "WamParams":
        """The true parameters of the twin's arm from a compiled MuJoCo model
        holding ``wam.xml`` (standalone, or the lab scene).

        Every body rigidly carried by WAM link i (its subtree up to the next
        WAM joint; the Talon's joints frozen at ``talon_q``) is lumped into
        link i and expressed in DH frame i (the site ``wam_base`` is DH frame
        0). Armature, damping (viscous) and frictionloss (Coulomb) come from
        the WAM joints' dofs (``with_friction=False`` zeroes the last two).
        Raises ``ValueError`` when the model's joints do not lie on the axes
        of Table B.1.
        """
        def jid(name):
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise ValueError(f"model has no joint {name!r}")
            return i

        wam_j = [jid(n) for n in WAM_JOINTS]
        link_body = [int(model.jnt_bodyid[j]) for j in wam_j]
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "wam_base")
        if site < 0:
            raise ValueError("model has no site 'wam_base'")
        data = mujoco.MjData(model)
        for name, v in zip(TALON_JOINTS, finite_vector(talon_q, 3, "talon_q")):
            data.qpos[model.jnt_qposadr[jid(name)]] = v
        mujoco.mj_kinematics(model, data)
        q_arm = data.qpos[model.jnt_qposadr[wam_j]].copy()
        R_w0 = data.site_xmat[site].reshape(3, 3).copy()
        p_w0 = data.site_xpos[site].copy()
        R, o = forward_kinematics(q_arm)
        R_wi = R_w0 @ R  # DH frames in the world
        p_wi = p_w0 + o @ R_w0.T
        for k, j in enumerate(wam_j):
            # joint k+1 must turn about z_k through o_k (Table B.1)
            if (np.linalg.norm(data.xaxis[j] - R_wi[k][:, 2]) > 1e-6
                    or np.linalg.norm(data.xanchor[j] - p_wi[k]) > 1e-6):
                raise ValueError(f"joint {WAM_JOINTS[k]} is not on the DH axis z{k} of Table B.1")

        def owner(b: int) -> int:
            while b > 0:
                if b in link_body:
                    return link_body.index(b)
                b = int(model.body_parentid[b])
            return -1

        m = np.zeros(4)
        h = np.zeros((4, 3))
        I = np.zeros((4, 3, 3))
        for b in range(1, model.nbody):
            k = owner(b)
            if k < 0 or model.body_mass[b] == 0.0:
                continue
            mb = float(model.body_mass[b])
            Rk, ok = R_wi[k + 1], p_wi[k + 1]
            c = Rk.T @ (data.xipos[b] - ok)
            Rb = Rk.T @ data.ximat[b].reshape(3, 3)
            Ic = Rb @ np.diag(model.body_inertia[b]) @ Rb.T
            m[k] += mb
            h[k] += mb * c
            I[k] += Ic + mb * ((c @ c) * _EYE3 - np.outer(c, c))
        dofs = model.jnt_dofadr[wam_j]
        zero = np.zeros(4)
        return cls(
            mass=m,
            first_moment=h,
            inertia=I,
            armature=model.dof_armature[dofs].copy(),
            viscous=model.dof_damping[dofs].copy() if with_friction else zero,
            coulomb=model.dof_frictionloss[dofs].copy() if with_friction else zero,
            gravity=R_w0.T @ model.opt.gravity,
        )


def _inertia_from(iota: np.ndarray) -> np.ndarray:
    xx, xy, xz, yy, yz, zz = iota
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def params_from_vector(a, gravity=GRAVITY_WAM) -> WamParams:
    """``WamParams`` from a full 52-vector (inverse of ``WamParams.vector``;
    fails on a negative mass or friction, as the constructor does)."""
    a = finite_vector(a, N_PARAMS, "a")
    links = a[:40].reshape(4, 10)
    return WamParams(
        mass=links[:, 0],
        first_moment=links[:, 1:4],
        inertia=np.array([_inertia_from(links[i, 4:]) for i in range(4)]),
        armature=np.maximum(a[ARMATURE0:ARMATURE0 + 4], 0.0),
        viscous=a[VISCOUS0:VISCOUS0 + 4],
        coulomb=a[COULOMB0:COULOMB0 + 4],
        gravity=gravity,
    )


def load_wam_model(path: str | Path = WAM_XML, zero_frictionloss: bool = False) -> mujoco.MjModel:
    """The twin's arm (``wam.xml``) standalone, from an absolute path (its
    Talon is attached from a file beside it). ``zero_frictionloss`` zeroes
    every dof's dry friction (for comparisons with ``mj_inverse``)."""
    model = mujoco.MjModel.from_xml_path(str(Path(path).resolve()))
    if zero_frictionloss:
        model.dof_frictionloss[:] = 0.0
    return model


# --------------------------------------------------------------------------
# The Newton-Euler pass
# --------------------------------------------------------------------------


class LinkMotion:
    """One vectorised Newton-Euler forward pass at (q, q', qr', qr'').

    ``T`` (5, 4, 4): DH frames. ``Jb`` (4 links, 4 joints, 6): body Jacobian
    of each link in its own DH frame (angular; linear velocity of the frame
    origin), zero for joints beyond the link. ``W`` (4, 3, 6): per link, its
    actual velocity, reference velocity and reference spatial acceleration
    (including -g), in its frame. ``F`` (4, 42): the features the link
    regressor is linear in, (v outer vr) and ar (see ``_FEAT_T``).
    """

    __slots__ = ("T", "Jb", "W", "F")

    def __init__(self, T, Jb, W, F):
        self.T, self.Jb, self.W, self.F = T, Jb, W, F


#: The q-only part of recent forward passes, q's bytes -> (T, S, XT), read-only, most recent last.
_GEOMETRY: dict[bytes, tuple] = {}
#: How many q ``_GEOMETRY`` keeps: the measured joints take a few quantised values while the
#: arm holds still or turns slowly (4 keep ~60 % of a catch's 200 Hz passes).
_GEOMETRY_KEEP = 4


def _link_geometry(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The frames T, joint axes S and the transposed inverse adjoints XT of a pass at q
    (all that depends on q alone), kept for the last few q."""
    key = q.tobytes()
    g = _GEOMETRY.pop(key, None)
    if g is None:
        T = frames(q)
        # Ad(T_k) = [[R, 0], [[o]R, R]]: its third column is the Plucker axis of
        # joint k+1 about the base origin, (z_k, o_k x z_k); its inverse transpose
        # [[R, [o]R], [0, R]] turns base-frame row vectors into frame k.
        R = T[:, :3, :3]
        oR = _skew(T[:, :3, 3].copy()) @ R
        S = np.empty((4, 6))
        S[:, :3] = T[:4, :3, 2]
        S[:, 3:] = oR[:4, :, 2]
        XT = np.zeros((4, 6, 6))
        XT[:, :3, :3] = R[1:]
        XT[:, 3:, 3:] = R[1:]
        XT[:, :3, 3:] = oR[1:]
        g = (T, S, XT)
        for x in g:
            x.flags.writeable = False
        if len(_GEOMETRY) >= _GEOMETRY_KEEP:
            _GEOMETRY.pop(next(iter(_GEOMETRY)), None)  # the least recently used
    _GEOMETRY[key] = g
    return g


def link_motion(q, qd, qd_r, qdd_r, gravity=GRAVITY_WAM) -> LinkMotion:
    """Forward pass of the Slotine-Li Newton-Euler algorithm (module
    docstring): world-frame joint axes s_j, the actual and reference link
    velocities and reference spatial accelerations as cumulative sums, all
    turned into the links' own frames. Inputs are not validated (hot path)."""
    T, S, XT = _link_geometry(np.asarray(q, dtype=float))
    Q = np.array((qd, qd_r, qdd_r), dtype=float)
    SQ = Q.T[:, :, None] * S[:, None, :]  # s_j q'_j, s_j qr'_j, s_j qr''_j
    SQ[0, 2, 3:] -= gravity  # the base's fictitious acceleration -g
    C = (_TRI4 @ SQ.reshape(4, 18)).reshape(4, 3, 6)  # sums over j <= i
    # the J' qr' part of the reference acceleration: sum_j (v_j x s_j) qr'_j
    C[:, 2] += _TRI4 @ ((C[:, 0, :, None] * SQ[:, 1, None, :]).reshape(4, 36) @ _CRM)
    G = np.empty((4, 7, 6))
    G[:, :4] = S
    G[:, 4:] = C
    Wall = G @ XT
    Jb = Wall[:, :4] * _TRIL
    W = Wall[:, 4:]
    F = np.empty((4, 42))
    F[:, :36] = (W[:, 0, :, None] * W[:, 1, None, :]).reshape(4, 36)
    F[:, 36:] = W[:, 2]
    return LinkMotion(T, Jb, W, F)


def link_regressor_reference(v, vr, ar) -> np.ndarray:
    """A_i (n, 6, 10) with f_i = M_i ar_i + v_i x* (M_i vr_i) = A_i pi_i in
    link i's frame (moment about the frame origin, then force), from stacked
    spatial velocities v, vr and acceleration ar (n, 6) in that frame.
    Written out term by term; ``_FEAT_T`` is its fast equivalent."""
    n = v.shape[0]
    w, lv, wr, lvr, dwr, lar = v[:, :3], v[:, 3:], vr[:, :3], vr[:, 3:], ar[:, :3], ar[:, 3:]
    Kw, Kv, Kwr, Kvr, Kdwr, Kar = (_skew(x) for x in (w, lv, wr, lvr, dwr, lar))
    Lwr = (wr @ _L_MAP).reshape(n, 3, 6)
    Ldwr = (dwr @ _L_MAP).reshape(n, 3, 6)
    A = np.zeros((n, 6, 10))
    # m: n = v x vr; f = ar + w x vr
    A[:, :3, 0] = np.cross(lv, lvr)
    A[:, 3:, 0] = lar + np.cross(w, lvr)
    # h: n = h x ar + w x (h x vr) - v x (h x wr); f = -h x dwr - w x (h x wr)
    A[:, :3, 1:4] = -Kar - Kw @ Kvr + Kv @ Kwr
    A[:, 3:, 1:4] = Kdwr + Kw @ Kwr
    # I: n = I dwr + w x (I wr)
    A[:, :3, 4:] = Ldwr + Kw @ Lwr
    return A


def _feature_map() -> np.ndarray:
    """A_i is bilinear in (v, vr) plus linear in ar: flat A = F @ _FEAT_T with
    F = ((v outer vr).ravel(), ar). Built by probing the reference form."""
    E = np.eye(6)
    rows = [link_regressor_reference(E[[a]], E[[b]], np.zeros((1, 6)))[0].ravel()
            for a in range(6) for b in range(6)]
    rows += [link_regressor_reference(np.zeros((1, 6)), np.zeros((1, 6)), E[[k]])[0].ravel() for k in range(6)]
    return np.array(rows)


_FEAT_T = _feature_map()


def link_regressor(mo: LinkMotion) -> np.ndarray:
    """A_i (4, 6, 10) of each link at this pass (``link_regressor_reference``
    in one product)."""
    return (mo.F @ _FEAT_T).reshape(4, 6, 10)


def _signum(x: np.ndarray, eps: float) -> np.ndarray:
    return np.tanh(x / eps) if eps > 0.0 else np.sign(x)


def regressor(q, qd, qd_r, qdd_r, gravity=GRAVITY_WAM, coulomb_eps: float = 0.0,
              out: np.ndarray | None = None) -> np.ndarray:
    """Y (4 x 52) with Y a = H qr'' + C(q, q') qr' + G + F_v qr' + F_c sgn(qr')
    (eqs. 3.11, 3.13) for the full parameter vector a. ``coulomb_eps`` > 0
    replaces sgn by tanh(v / eps). Inputs are not validated (hot path)."""
    mo = link_motion(q, qd, qd_r, qdd_r, gravity)
    return regressor_from_motion(mo, qd_r, qdd_r, coulomb_eps, out)


def regressor_from_motion(mo: LinkMotion, qd_r, qdd_r, coulomb_eps: float = 0.0,
                          out: np.ndarray | None = None) -> np.ndarray:
    """``regressor`` from a forward pass already made at (q, q', qr', qr'')."""
    Yl = mo.Jb @ link_regressor(mo)  # (link, joint, 10)
    Y = np.zeros((4, N_PARAMS)) if out is None else out
    Y[:, :40] = Yl.transpose(1, 0, 2).reshape(4, 40)
    Y[:, 40:] = 0.0
    qd_r = np.asarray(qd_r, dtype=float)
    Y[_IDX4, ARMATURE0 + _IDX4] = qdd_r
    Y[_IDX4, VISCOUS0 + _IDX4] = qd_r
    Y[_IDX4, COULOMB0 + _IDX4] = _signum(qd_r, coulomb_eps)
    return Y


def link_force_map(pi) -> np.ndarray:
    """(42, 6) map from a pass's features to the spatial force of a link with
    inertial parameters ``pi`` (10,): f = F_i @ link_force_map(pi)."""
    return _FEAT_T.reshape(42, 6, 10) @ np.asarray(pi, dtype=float)


#: Features-to-force map of a unit point mass at the grasp centre.
_PAYLOAD_MAP = link_force_map(point_mass_vector(1.0, GRASP_CENTRE_4))


def payload_column(mo: LinkMotion, pos_4=None, radius: float = 0.0) -> np.ndarray:
    """d(Y a)/d m_payload (4,): the regressor column of a unit-mass sphere of
    ``radius`` carried by link 4 at ``pos_4`` (default the grasp centre: a
    held ball), for the pass ``mo``."""
    fmap = _PAYLOAD_MAP if pos_4 is None and radius == 0.0 else link_force_map(
        point_mass_vector(1.0, GRASP_CENTRE_4 if pos_4 is None else pos_4, radius))
    return mo.Jb[3] @ (mo.F[3] @ fmap)


# --------------------------------------------------------------------------
# Base parameters
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """Base (minimal) parameters: Y_full = Y_full[:, columns] @ beta.

    ``columns``: indices of the independent columns of the full regressor;
    ``beta`` (n_base x 52): a_base = beta a; ``names``: the full parameter
    each base parameter is named after (it absorbs the dependent ones).
    """

    columns: np.ndarray
    beta: np.ndarray

    @property
    def n(self) -> int:
        return len(self.columns)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(PARAM_NAMES[c] for c in self.columns)

    def of(self, a) -> np.ndarray:
        """a_base = beta a for a full vector (or ``WamParams``)."""
        a = a.vector() if isinstance(a, WamParams) else finite_vector(a, N_PARAMS, "a")
        return self.beta @ a

    def full(self, a_base) -> np.ndarray:
        """A full 52-vector with the same torques (base values in the base
        columns, zeros elsewhere): Y a_full = Y_base a_base."""
        a = np.zeros(N_PARAMS)
        a[self.columns] = finite_vector(a_base, self.n, "a_base")
        return a


def find_base_parameters(gravity=GRAVITY_WAM, n_samples: int = 40, seed: int = 0,
                         order=None, rtol: float = 1e-9) -> BaseParameters:
    """Base parameters found numerically (Gautier 1990): stack the full
    regressor at random states, keep each column (in ``order``, default the
    ``PARAM_NAMES`` order) that is not in the span of those kept before, and
    express every dropped column in the kept ones by least squares (exact to
    rounding)."""
    rng = np.random.default_rng(seed)

    def stack() -> np.ndarray:
        return np.vstack([regressor(*(rng.uniform(-3.0, 3.0, 4) for _ in range(4)), gravity)
                          for _ in range(n_samples)])

    W = stack()
    norms = np.linalg.norm(W, axis=0)
    W[:, norms < rtol * norms.max()] = 0.0  # rounding noise: the parameter does not act
    Wn = W / np.maximum(norms, 1e-300)
    if order is None:
        order = range(N_PARAMS)
    keep: list[int] = []
    for c in order:
        if np.linalg.norm(Wn[:, c]) < rtol:
            continue  # the column is identically zero: the parameter does not act
        if keep:
            Q, _ = np.linalg.qr(Wn[:, keep])
            if np.linalg.norm(Wn[:, c] - Q @ (Q.T @ Wn[:, c])) < 1e-7:
                continue
        keep.append(c)
    keep_arr = np.array(sorted(keep))
    # coefficients from fresh samples: Y_full = Y[:, keep] K
    W = stack()
    K, *_ = np.linalg.lstsq(W[:, keep_arr], W, rcond=None)
    K[np.abs(K) < 1e-10] = 0.0
    K[:, keep_arr] = np.eye(len(keep_arr))
    return BaseParameters(keep_arr, K)


#: Base parameters of Table B.1 with gravity along -z of the WAM frame.
BASE = find_base_parameters()


# --------------------------------------------------------------------------
# The model of one arm
# --------------------------------------------------------------------------


class WamModel:
    """The stack's dynamic model of one arm (parameters ``WamParams``):
    inverse dynamics, the Slotine-Li torque, H, C, G, friction, energies.
    Inputs are validated in the public methods (use ``slotine_li_torque_fast``
    in loops that already hold clean arrays)."""

    def __init__(self, params: WamParams, coulomb_eps: float = 0.0):
        if not isinstance(params, WamParams):
            raise ValueError("WamModel needs WamParams")
        self.params = params
        self.coulomb_eps = float(coulomb_eps)
        if not (math.isfinite(self.coulomb_eps) and self.coulomb_eps >= 0.0):
            raise ValueError(f"coulomb_eps must be >= 0, got {coulomb_eps!r}")
        p = params
        # spatial inertias in each link frame: [[I, [h]], [[h]^T, m 1]]
        M = np.zeros((4, 6, 6))
        Kh = _skew(p.first_moment)
        M[:, :3, :3] = p.inertia
        M[:, :3, 3:] = Kh
        M[:, 3:, :3] = -Kh
        M[:, 3:, 3:] = p.mass[:, None, None] * _EYE3
        self._M = M
        links = self.vector[:40].reshape(4, 10)
        self._force_map = np.array([link_force_map(links[i]) for i in range(4)])  # (4, 42, 6)
        self.gravity = p.gravity.copy()

    @cached_property
    def vector(self) -> np.ndarray:
        """The full 52-parameter vector of this arm."""
        return self.params.vector()

    @property
    def spatial_inertias(self) -> np.ndarray:
        """M_i (4, 6, 6) in the link frames: [[I, [h]x], [-[h]x, m 1]]."""
        return self._M.copy()

    def _check(self, *xs):
        return [finite_vector(x, 4, n) for x, n in zip(xs, ("q", "qd", "qd_r", "qdd_r"))]

    def rigid_body_torque(self, mo: LinkMotion) -> np.ndarray:
        """sum_{i >= j} s_j . f_i with f_i = M_i ar_i + v_i x* (M_i vr_i): the
        rigid-body part of the Slotine-Li torque (no armature, no friction)."""
        f = (mo.F[:, None, :] @ self._force_map)[:, 0]
        return (mo.Jb @ f[:, :, None]).sum(axis=0)[:, 0]

    def slotine_li_torque_fast(self, q, qd, qd_r, qdd_r) -> np.ndarray:
        p = self.params
        mo = link_motion(q, qd, qd_r, qdd_r, self.gravity)
        return (self.rigid_body_torque(mo) + p.armature * qdd_r + p.viscous * qd_r
                + p.coulomb * _signum(np.asarray(qd_r, dtype=float), self.coulomb_eps))

    def slotine_li_torque(self, q, qd, qd_r, qdd_r) -> np.ndarray:
        """H qr'' + C(q, q') qr' + G + F_v qr' + F_c sgn(qr') (eq. 3.13)."""
        return self.slotine_li_torque_fast(*self._check(q, qd, qd_r, qdd_r))

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """tau = H q'' + C q' + G + F_v q' + F_c sgn(q') (recursive Newton-Euler)."""
        q, qd, qdd = self._check(q, qd, qdd)
        return self.slotine_li_torque_fast(q, qd, qd, qdd)

    def mass_matrix(self, q) -> np.ndarray:
        """H(q) = sum_i J_i^T M_i J_i + diag(armature) (composite inertia)."""
        (q,) = self._check(q)
        z = np.zeros(4)
        Jb = link_motion(q, z, z, z, self.gravity).Jb
        H = np.einsum("ika,iab,ilb->kl", Jb, self._M, Jb)
        H[_IDX4, _IDX4] += self.params.armature
        return H

    def gravity_torque(self, q) -> np.ndarray:
        """G(q): the torque that holds the arm still against gravity."""
        (q,) = self._check(q)
        z = np.zeros(4)
        return self.rigid_body_torque(link_motion(q, z, z, z, self.gravity))

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, q') of the Slotine-Li form (H' - 2C skew), column by column."""
        q, qd = self._check(q, qd)
        z = np.zeros(4)
        no_g = np.zeros(3)
        C = np.empty((4, 4))
        for k in range(4):
            e = np.zeros(4)
            e[k] = 1.0
            C[:, k] = self.rigid_body_torque(link_motion(q, qd, e, z, no_g))
        return C

    def friction(self, qd) -> np.ndarray:
        """F_v q' + F_c sgn(q'): the torque friction opposes."""
        (qd,) = self._check(qd)
        return self.params.viscous * qd + self.params.coulomb * _signum(qd, self.coulomb_eps)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """q'' = H^-1 (tau - C q' - G - friction): the nominal plant."""
        q, qd, tau = self._check(q, qd, tau)
        bias = self.slotine_li_torque_fast(q, qd, qd, np.zeros(4))
        return np.linalg.solve(self.mass_matrix(q), tau - bias)

    def kinetic_energy(self, q, qd) -> float:
        qd = finite_vector(qd, 4, "qd")
        return float(0.5 * qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q) -> float:
        """U = -sum_i g . (m_i o_i + R_i h_i), zero at the base origin."""
        (q,) = self._check(q)
        R, o = forward_kinematics(q)
        p = self.params
        com_moment = p.mass[:, None] * o[1:] + (R[1:] @ p.first_moment[:, :, None])[:, :, 0]
        return float(-(com_moment.sum(axis=0) @ self.gravity))
