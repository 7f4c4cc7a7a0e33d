"""Many rays from one point against a few MuJoCo geoms, in closed form (NumPy).

The fast camera path (``sim.fast_camera``) asks, per keyed pixel, whether the ray
from the focal point (occlusion) or from a light (shadows, 5.3.2) meets another geom
first. ``mujoco.mj_multiRay`` answers that against every geom of the scene (~1 us
per ray); when a conservative pre-test has already left only a few geoms that can
possibly be in the way, testing the rays against those few in whole-array NumPy is
several times cheaper.

``ray_geom(kind, size, pos, mat, pnt, vec)`` is MuJoCo's ``mju_rayGeom`` for many rays
(``vec`` n x 3, not necessarily unit) from one point ``pnt``: the same formulas, in the
same order (``engine_ray.c``: ``ray_quad``, ``ray_sphere``, ``ray_capsule``, ``ray_ellipsoid``,
``ray_cylinder``, ``ray_box``, ``ray_plane``), so that the distances agree with MuJoCo's
to the last bits or so (tests/test_geom_rays.py checks them against ``mju_rayGeom``).
Distances are in units of |vec| (``pnt + x vec`` is the hit), -1 where the ray misses.
Meshes, height fields and SDFs are not handled (``SUPPORTED``): callers fall back to
``mj_multiRay`` for those.
"""

from __future__ import annotations

import mujoco
import numpy as np

_MINVAL = 1e-15  # mjMINVAL

PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
BOX = int(mujoco.mjtGeom.mjGEOM_BOX)

#: geom types with a closed-form test here
SUPPORTED = frozenset((PLANE, SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX))


def _quad(a, b, c, both: bool = False):
    """Roots of a x^2 + 2 b x + c = 0 as ``ray_quad``: the smaller non-negative one (or
    -1), and with ``both`` the two roots (-1, -1 where there is none)."""
    det = b * b - a * c
    ok = det >= _MINVAL
    sq = np.sqrt(np.where(ok, det, 0.0))
    x0 = np.where(ok, (-b - sq) / a, -1.0)
    x1 = np.where(ok, (-b + sq) / a, -1.0)
    x = np.where(x0 >= 0, x0, np.where(x1 >= 0, x1, -1.0))
    return (x, x0, x1) if both else x


def _sphere(pos, dist_sqr: float, pnt, vec, a=None):
    """``ray_sphere``; the roots only where the determinant passes (the common miss is cheap)."""
    dif = pnt - pos
    if a is None:
        a = vec[:, 0] * vec[:, 0] + vec[:, 1] * vec[:, 1] + vec[:, 2] * vec[:, 2]
    b = vec[:, 0] * dif[0]
    b += vec[:, 1] * dif[1]
    b += vec[:, 2] * dif[2]
    c = dif[0] * dif[0] + dif[1] * dif[1] + dif[2] * dif[2] - dist_sqr
    det = b * b
    det -= a * c
    out = np.full(len(b), -1.0)
    idx = (det >= _MINVAL).nonzero()[0]
    if len(idx) == 0:
        return out
    bo, ao = b[idx], a[idx]
    sq = np.sqrt(det[idx])
    x0 = (-bo - sq) / ao
    x1 = (-bo + sq) / ao
    out[idx] = np.where(x0 >= 0, x0, np.where(x1 >= 0, x1, -1.0))
    return out


def _map(pos, mat, pnt, vec):
    """``ray_map``: the point and the ray directions in the geom's frame."""
    dif = pnt - pos
    m = mat.reshape(3, 3)
    lpnt = np.array([m[0, i] * dif[0] + m[1, i] * dif[1] + m[2, i] * dif[2] for i in range(3)])
    lvec = [vec[:, 0] * m[0, i] + vec[:, 1] * m[1, i] + vec[:, 2] * m[2, i] for i in range(3)]
    return lpnt, lvec


def _closer(x, sol, accept):
    """x = sol where accepted and (x < 0 or sol < x), as MuJoCo's running minimum."""
    take = accept & ((x < 0) | (sol < x))
    return np.where(take, sol, x)


def ray_geom(kind: int, size, pos, mat, pnt, vec, a=None) -> np.ndarray:
    """Ray distances (n,) from ``pnt`` along each row of ``vec`` to one geom (module
    docstring); ``a`` may pass the rays' squared lengths when the caller has them."""
    kind = int(kind)
    size = np.asarray(size, float)
    pos = np.asarray(pos, float)
    pnt = np.asarray(pnt, float)
    if kind == SPHERE:
        return _sphere(pos, size[0] * size[0], pnt, vec, a)
    if kind not in SUPPORTED:
        raise ValueError(f"no closed-form ray test for geom type {kind}")
    mat = np.asarray(mat, float)
    n = len(vec)
    with np.errstate(invalid="ignore", divide="ignore"):
        if kind == PLANE:
            lpnt, lvec = _map(pos, mat, pnt, vec)
            x = -lpnt[2] / lvec[2]
            p0 = lpnt[0] + x * lvec[0]
            p1 = lpnt[1] + x * lvec[1]
            ok = (lvec[2] <= -_MINVAL) & (x >= 0)
            if size[0] > 0:
                ok &= np.abs(p0) <= size[0]
            if size[1] > 0:
                ok &= np.abs(p1) <= size[1]
            return np.where(ok, x, -1.0)
        if kind == ELLIPSOID:
            lpnt, lv = _map(pos, mat, pnt, vec)
            s = 1.0 / (size * size)
            aa = s[0] * lv[0] * lv[0] + s[1] * lv[1] * lv[1] + s[2] * lv[2] * lv[2]
            bb = s[0] * lv[0] * lpnt[0] + s[1] * lv[1] * lpnt[1] + s[2] * lv[2] * lpnt[2]
            cc = s[0] * lpnt[0] * lpnt[0] + s[1] * lpnt[1] * lpnt[1] + s[2] * lpnt[2] * lpnt[2] - 1.0
            return _quad(aa, bb, cc)
        # capsule, cylinder, box: a bounding-sphere test first (as MuJoCo)
        if kind == CAPSULE:
            return _capsule(size, pos, mat, pnt, vec)
        elif kind == CYLINDER:
            ssz = size[0] * size[0] + size[1] * size[1]
        else:
            ssz = size[0] * size[0] + size[1] * size[1] + size[2] * size[2]
        near = _sphere(pos, ssz, pnt, vec, a) >= 0
        out = np.full(n, -1.0)
        if not near.any():
            return out
        sel = near.nonzero()[0]
        v = vec[sel]
        lpnt, lv = _map(pos, mat, pnt, v)
        x = np.full(len(sel), -1.0)
        r2 = size[0] * size[0]
        if kind == BOX:
            iface = ((1, 2), (0, 2), (0, 1))
            for i in range(3):
                nz = np.abs(lv[i]) > _MINVAL
                j0, j1 = iface[i]
                for side in (-1.0, 1.0):
                    sol = (side * size[i] - lpnt[i]) / lv[i]
                    p0 = lpnt[j0] + sol * lv[j0]
                    p1 = lpnt[j1] + sol * lv[j1]
                    x = _closer(x, sol, nz & (sol >= 0) & (np.abs(p0) <= size[j0]) & (np.abs(p1) <= size[j1]))
        else:
            if kind == CYLINDER:
                nz = np.abs(lv[2]) > _MINVAL
                for side in (-1.0, 1.0):
                    sol = (side * size[1] - lpnt[2]) / lv[2]
                    p0 = lpnt[0] + sol * lv[0]
                    p1 = lpnt[1] + sol * lv[1]
                    x = _closer(x, sol, nz & (sol >= 0) & (p0 * p0 + p1 * p1 <= r2))
            # the round side
            aa = lv[0] * lv[0] + lv[1] * lv[1]
            bb = lv[0] * lpnt[0] + lv[1] * lpnt[1]
            cc = lpnt[0] * lpnt[0] + lpnt[1] * lpnt[1] - r2
            sol = _quad(aa, bb, cc)
            x = _closer(x, sol, (sol >= 0) & (np.abs(lpnt[2] + sol * lv[2]) <= size[1]))
            if kind == CAPSULE:
                aa = lv[0] * lv[0] + lv[1] * lv[1] + lv[2] * lv[2]
                for side in (1.0, -1.0):  # top cap, then bottom cap
                    ld2 = lpnt[2] - side * size[1]
                    bb = lv[0] * lpnt[0] + lv[1] * lpnt[1] + lv[2] * ld2
                    cc = lpnt[0] * lpnt[0] + lpnt[1] * lpnt[1] + ld2 * ld2 - r2
                    _, x0, x1 = _quad(aa, bb, cc, both=True)
                    for xi in (x0, x1):
                        z = lpnt[2] + xi * lv[2]
                        half = z >= size[1] if side > 0 else z <= -size[1]
                        x = _closer(x, xi, (xi >= 0) & half)
        out[sel] = x
        return out


def _capsule(size, pos, mat, pnt, vec):
    """``ray_capsule`` for many rays. The round side's quadratic is solved for every
    ray; the caps (each inside the infinite cylinder round the axis) only for the rays
    that meet that cylinder or run along the axis. The geom-frame directions come from
    one matrix product (so they may differ from MuJoCo's by an ulp)."""
    r, h = float(size[0]), float(size[1])
    M = mat.reshape(3, 3)
    dif = pnt - pos
    lp0, lp1, lp2 = (float(dif @ M[:, i]) for i in range(3))
    L = M.T @ vec.T  # (3, n) geom-frame directions
    lx, ly, lz = L[0], L[1], L[2]
    aa = lx * lx
    aa += ly * ly
    bb = lx * lp0
    bb += ly * lp1
    cc = lp0 * lp0 + lp1 * lp1 - r * r
    det = bb * bb
    det -= aa * cc
    n = len(aa)
    out = np.full(n, -1.0)
    af = aa + lz * lz
    idx = ((det >= _MINVAL) | (aa <= 1e-12 * af)).nonzero()[0]
    if len(idx) == 0:
        return out
    if len(idx) < n:
        aa, bb, det, lz, af = aa[idx], bb[idx], det[idx], lz[idx], af[idx]
    x = np.full(len(idx), -1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = det >= _MINVAL
        sq = np.sqrt(np.where(ok, det, 0.0))
        x0 = (-bb - sq) / aa
        x1 = (-bb + sq) / aa
        sol = np.where(ok, np.where(x0 >= 0, x0, np.where(x1 >= 0, x1, -1.0)), -1.0)
        x = _closer(x, sol, (sol >= 0) & (np.abs(lp2 + sol * lz) <= h))
        for side in (1.0, -1.0):  # top cap, then bottom cap
            ld2 = lp2 - side * h
            bc = bb + lz * ld2
            ccap = cc + ld2 * ld2
            dc = bc * bc - af * ccap
            okc = dc >= _MINVAL
            if not okc.any():
                continue
            sqc = np.sqrt(np.where(okc, dc, 0.0))
            for xi in ((-bc - sqc) / af, (-bc + sqc) / af):
                z = lp2 + xi * lz
                x = _closer(x, xi, okc & (xi >= 0) & ((z >= h) if side > 0 else (z <= -h)))
    out[idx] = x
    return out
