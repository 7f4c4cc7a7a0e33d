"""The fast geometric camera path (sim/fast_camera.py) against geometry and against the rendered path.

The rendered part renders ~15 scenes (two cameras each, ~30 frames): seeded ball
positions across the room (bright and dim), the ball at the window's edges, behind the
thrower's and the Talon's hands, fully hidden, and out of view. Its agreement figures
are printed (run with ``-s``).

The optimised path (``_sphere_fast``, clearance tests, closed-form blob) is compared
with ``_ReferenceFastCameras``, a frozen copy of the original per-pixel implementation
(the methods as they were before the speed work), on seeded scenes.
"""

from __future__ import annotations

import math

import cv2
import mujoco
import numpy as np
import pytest

from activecatch.config import DEFAULT
from activecatch.geometry.gimbal import project
from activecatch.geometry.stereo import aim
from activecatch.sim.fast_camera import (
    _BOX,
    _SPHERE,
    FastCameraParams,
    FastCameras,
    GeometricBoard,
    _Object,
    _power,
)
from activecatch.sim.thrower import sample_toss
from activecatch.sim.twin import Twin
from activecatch.sim.vision_link import train_ball_colour
from activecatch.vision import BoardParams, ColourHistogram, ColourTable, VisionBoard
from activecatch.vision.board import FrameContent, boundary_length, find_blobs

CAM = DEFAULT.camera
RENDERED = (1, 1, 1, 0, 0, 0)
NO_JITTER = FastCameraParams(gain_jitter_sd=0.0)
_ = (_BOX, _SPHERE, _Object, _power)  # used by the reference copy below


class _ReferenceFastCameras(FastCameras):
    """The original implementation of the geometric path (per-pixel lists, every
    occluder candidate and shadow ray as first written), kept verbatim as the reference
    the optimised path must reproduce."""

    def _pose(self, data: mujoco.MjData, k: int) -> tuple[np.ndarray, np.ndarray]:
        cam = self.camera_ids[k]
        O = np.array(data.cam_xpos[cam])
        # columns: image right, image down, forward (the pin-hole frame of geometry.gimbal)
        R = np.array(data.cam_xmat[cam]).reshape(3, 3) * np.array([1.0, -1.0, -1.0])
        return O, R

    def _bbox_sphere(self, c: np.ndarray, rho: float) -> tuple[int, int, int, int] | None:
        """Pixel rows/cols (inclusive start, exclusive stop) of a sphere's silhouette in the window."""
        X, Y, Z = c
        if Z - rho <= self._near:
            return None  # behind the focal point or cut by the near plane: not imaged
        cm = self.camera_model
        lims = []
        for a, f, cc in ((X, cm.fx, cm.cx), (Y, cm.fy, cm.cy)):
            phi = math.atan2(a, Z)
            alpha = math.asin(min(1.0, rho / math.hypot(a, Z)))
            lims.append((cc + f * math.tan(phi - alpha), cc + f * math.tan(phi + alpha)))
        (cl, ch), (rl, rh) = lims
        return self._clip_box(rl, rh, cl, ch)

    def _clip_box(self, rl: float, rh: float, cl: float, ch: float) -> tuple[int, int, int, int] | None:
        r0 = max(self._r0, math.ceil(rl))
        r1 = min(self._r1, math.floor(rh) + 1)
        c0 = max(self._c0, math.ceil(cl))
        c1 = min(self._c1, math.floor(ch) + 1)
        if r0 >= r1 or c0 >= c1:
            return None
        return r0, r1, c0, c1

    def _bbox_points(self, pts_cam: np.ndarray) -> tuple[int, int, int, int] | None:
        """Window bbox of the projections of points (cam frame); whole window if any is
        not in front of the near plane but some are."""
        z = pts_cam[:, 2]
        if np.all(z <= self._near):
            return None
        if np.any(z <= self._near):
            return self._r0, self._r1, self._c0, self._c1
        cm = self.camera_model
        col = cm.cx + cm.fx * pts_cam[:, 0] / z
        row = cm.cy + cm.fy * pts_cam[:, 1] / z
        return self._clip_box(row.min(), row.max(), col.min(), col.max())

    def _footprint(self, data, obj: _Object, O, R):
        """Pixels of the object inside the window: bbox, hit mask, ray parameter t and the
        hit points and normals (cam frame) of the hit pixels; None if nothing is imaged."""
        g = obj.geom
        C_w = np.array(data.geom_xpos[g])
        c = R.T @ (C_w - O)
        if obj.kind == _SPHERE:
            rho = float(self.model.geom_size[g, 0])
            box = self._bbox_sphere(c, rho)
            if box is None:
                return None
            r0, r1, c0, c1 = box
            u = self._u[c0:c1][None, :]
            v = self._v[r0:r1][:, None]
            rho_e = rho - self._shrink * c[2]
            if rho_e <= 0:
                return None
            b = u * c[0] + v * c[1] + c[2]
            a = u * u + v * v + 1.0
            disc = b * b - a * (c @ c - rho_e * rho_e)
            hit = disc >= 0.0
            if not hit.any():
                return None
            uu = np.broadcast_to(u, hit.shape)[hit]
            vv = np.broadcast_to(v, hit.shape)[hit]
            # the true sphere (not the shrunk one) is what is lit
            disc_t = b[hit] ** 2 - a[hit] * (c @ c - rho * rho)
            t = (b[hit] - np.sqrt(np.maximum(disc_t, 0.0))) / a[hit]
            P = np.stack([uu * t, vv * t, t], axis=1)
            n = (P - c) / rho
            return box, hit, t, P, n, c
        # box: slab test in the box frame; first a quick look at its bounding sphere
        rb = float(self.model.geom_rbound[g])
        if c[2] - rb > self._near and self._bbox_sphere(c, rb) is None:
            return None
        h = np.array(self.model.geom_size[g], float)
        Rb = R.T @ np.array(data.geom_xmat[g]).reshape(3, 3)  # box axes in the cam frame
        corners = c + (np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h) @ Rb.T
        box = self._bbox_points(corners)
        if box is None:
            return None
        r0, r1, c0, c1 = box
        shape = (r1 - r0, c1 - c0)
        d = np.empty(shape + (3,))
        d[..., 0] = self._u[c0:c1][None, :]
        d[..., 1] = self._v[r0:r1][:, None]
        d[..., 2] = 1.0
        db = d @ Rb  # ray directions in the box frame
        ob = Rb.T @ (-c)  # focal point in the box frame
        depth = max(float(c[2]), self._near)
        he = np.maximum(h - self._shrink * depth, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / db
            t1 = (-he - ob) * inv
            t2 = (he - ob) * inv
        tmin = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
        tmax = np.where(np.isnan(t1), np.inf, np.maximum(t1, t2))
        tn = tmin.max(axis=-1)
        tf = tmax.min(axis=-1)
        hit = (tn <= tf) & (tn > 0)
        if not hit.any():
            return None
        axis = tmin.argmax(axis=-1)[hit]
        dh = d[hit]
        # the true box is lit; the face hit by the shrunk box is the true one for all but rim pixels
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.nanmax(np.minimum((-h - ob) / db[hit], (h - ob) / db[hit]), axis=-1)
        P = dh * t[:, None]
        sign = -np.sign(db[hit][np.arange(len(axis)), axis])
        n = Rb[:, axis].T * sign[:, None]
        return box, hit, t, P, n, c

    def _colour(self, data, obj: _Object, O, R, P, n, c, gain: float) -> np.ndarray:
        """Predicted 8-bit RGB (N x 3) of hit points P with normals n (cam frame)."""
        L = self._lights
        rgba = obj.rgba
        base = obj.emission * rgba + (L.ambient + (L.head_ambient if L.head_active else 0.0)) * rgba
        act = self._active_lights
        lpos_w = np.asarray(data.light_xpos, float)[act]
        lpos = (lpos_w - O) @ R  # light positions, cam frame
        ldir = np.asarray(data.light_xdir, float)[act] @ R
        exact = self.params.exact_lighting
        # per light: direction (3,) or (N, 3), factor (scalar or (N,)), lit mask or None
        if exact:
            to_l = lpos[:, None, :] - P[None, :, :]  # k x N x 3
            dist = np.sqrt((to_l * to_l).sum(-1))
            lv = to_l / dist[..., None]
            cs = -(lv * ldir[:, None, :]).sum(-1)
        else:
            to_l = lpos - c
            dist = np.sqrt((to_l * to_l).sum(-1))
            lv = to_l / dist[:, None]
            cs = -(lv * ldir).sum(-1)
        a = L.attenuation[act]
        if exact:
            f = 1.0 / (a[:, 0, None] + a[:, 1, None] * dist + a[:, 2, None] * dist * dist)
            spot_f = np.where(cs >= L.cos_cutoff[act, None], np.maximum(cs, 0.0) ** L.exponent[act, None], 0.0)
            f = np.where(L.spot[act, None], f * spot_f, f)
            dirl = L.directional[act]
            if dirl.any():
                lv[dirl] = -ldir[dirl][:, None, :]
                f[dirl] = 1.0
        else:
            f = 1.0 / (a[:, 0] + a[:, 1] * dist + a[:, 2] * dist * dist)
            spot_f = np.where(cs >= L.cos_cutoff[act], np.maximum(cs, 0.0) ** L.exponent[act], 0.0)
            f = np.where(L.spot[act], f * spot_f, f)
            dirl = L.directional[act]
            if dirl.any():
                lv[dirl] = -ldir[dirl]
                f[dirl] = 1.0
        lit = [None] * len(act)
        if self.params.shadows:
            C_w = None
            P_w = None
            for j in np.flatnonzero(L.castshadow[act]):
                if not np.any(f[j] > 0):
                    continue
                if C_w is None:
                    C_w = O + R @ c
                state = self._shadow_state(data, obj, C_w, int(act[j]))
                if state == 0:
                    f[j] = 0.0
                elif state < 0:  # a shadow edge crosses the object: one ray per pixel
                    if P_w is None:
                        P_w = O + P @ R.T
                    lit[j] = self._lit_pixels(data, obj, lpos_w[j], P_w)
        diffuse = L.diffuse[act] * rgba
        specular = L.specular[act] * obj.specular
        use_spec = self.params.specular and obj.specular > 0
        shin = 128.0 * obj.shininess
        if exact:
            ndl = np.maximum((n[None] * lv).sum(-1), 0.0) * f  # k x N
            for j, m_lit in enumerate(lit):
                if m_lit is not None:
                    ndl[j] *= m_lit
            col = ndl.T @ diffuse
            if use_spec and specular.any():
                vv = -P / np.sqrt((P * P).sum(1))[:, None]
                hv = lv + vv[None]
                hv /= np.sqrt((hv * hv).sum(-1))[..., None]
                ndh = _power(np.maximum((n[None] * hv).sum(-1), 0.0), shin) * (ndl > 0) * f
                col += ndh.T @ specular
        else:
            on = np.flatnonzero(f > 0)
            Lm = lv[on].T  # 3 x k'
            ndl = n @ Lm
            np.maximum(ndl, 0.0, out=ndl)
            for jj, j in enumerate(on):
                if lit[j] is not None:
                    ndl[:, jj] *= lit[j]
            col = ndl @ (diffuse[on] * f[on, None])
            S = specular[on] * f[on, None]
            if use_spec and S.any():
                view_c = -c / math.sqrt(c @ c)  # toward the camera, at the object's centre
                Hm = Lm + view_c[:, None]
                Hm /= np.sqrt((Hm * Hm).sum(0))
                ndh = _power(np.maximum(n @ Hm, 0.0), shin)
                ndh[ndl <= 0] = 0.0
                col += ndh @ S
        if L.head_active:
            # the headlight: directional, along the line of sight (toward the camera = -z)
            col += np.maximum(-n[:, 2], 0.0)[:, None] * (L.head_diffuse * rgba)
        if obj.kind == _SPHERE:
            col *= self.params.sphere_light_gain
        col += base
        if gain != 1.0:
            col *= gain
        np.clip(col, 0.0, 1.0, out=col)
        return (col * 255.0 + 0.5).astype(np.uint8)

    def _shadow_state(self, data, obj: _Object, C_w: np.ndarray, i: int) -> int:
        """Light i on the object (5.3.2's shadows): 1 lit, 0 in shadow, -1 a shadow edge
        crosses it. Rays from the light to the centre and four points around it."""
        lpos = np.array(data.light_xpos[i])
        if self._lights.directional[i]:
            vec = -np.array(data.light_xdir[i])
            start = C_w + vec * (float(self.model.geom_rbound[obj.geom]) + 1e-4)
            dist = mujoco.mj_ray(self.model, data, start, vec, self._groups, 1, obj.body, self._geomid)
            return 0 if dist >= 0 else 1
        u = C_w - lpos
        du = math.sqrt(u @ u)
        if du <= 0:
            return 1
        u = u / du
        # two unit vectors across the light's direction
        a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = a - (a @ u) * u
        e1 /= math.sqrt(e1 @ e1)
        e2 = np.array([u[1] * e1[2] - u[2] * e1[1], u[2] * e1[0] - u[0] * e1[2], u[0] * e1[1] - u[1] * e1[0]])
        r = 0.9 * float(self.model.geom_rbound[obj.geom])
        n_lit = 0
        for pt in (C_w, C_w + r * e1, C_w - r * e1, C_w + r * e2, C_w - r * e2):
            vec = pt - lpos
            dist = mujoco.mj_ray(self.model, data, lpos, vec, self._groups, 1, -1, self._geomid)
            n_lit += not (dist >= 0 and int(self._geomid[0]) != obj.geom and dist < 1.0 - 1e-6)
        return 1 if n_lit == 5 else (0 if n_lit == 0 else -1)

    def _lit_pixels(self, data, obj: _Object, lpos: np.ndarray, pts_w: np.ndarray) -> np.ndarray:
        """Per point: does the segment from the light reach it (or the object) unblocked?"""
        vec = np.ascontiguousarray((pts_w - lpos).reshape(-1))
        nray = len(pts_w)
        gid = np.empty(nray, np.int32)
        dist = np.empty(nray)
        mujoco.mj_multiRay(self.model, data, lpos, vec, self._groups, 1, -1, gid, dist, None, nray, math.inf)
        return ~((gid >= 0) & (gid != obj.geom) & (dist < 1.0 - 1e-6))

    def _occlusion(self, data, k: int, obj: _Object, O, R, c, box, t, pix_r, pix_c):
        """Boolean per keyed pixel: hidden behind another geom (rays only where needed)."""
        m = self.model
        rho_t = float(m.geom_rbound[obj.geom])
        dC = float(np.linalg.norm(c))
        if dC <= rho_t:
            return None
        idx = self._occ_idx[k]
        gid = self._occluders[idx]
        C_w = O + R @ c
        u = (C_w - O) / dC
        # 1. bounding spheres (planes: infinite) outside the cone from the focal point to the object
        xpos = np.asarray(data.geom_xpos)[gid]
        to_g = xpos - O
        dg = np.sqrt((to_g * to_g).sum(1))
        rb = self._rb_inf[idx]
        with np.errstate(invalid="ignore", divide="ignore"):
            cos_ang = (to_g @ u) / dg
            reach = math.asin(min(1.0, rho_t / dC)) + np.arcsin(np.minimum(rb / dg, 1.0))
            cand = (dg <= rb) | ((cos_ang >= np.cos(np.minimum(reach, math.pi))) & (dg - rb < dC + rho_t))
        cand &= gid != obj.geom
        if not cand.any():
            return None
        sub = np.flatnonzero(cand)
        idx, gid = idx[sub], gid[sub]
        xmat = np.asarray(data.geom_xmat)[gid].reshape(-1, 3, 3)
        centre = xpos[sub] + np.einsum("nij,nj->ni", xmat, self._aabb_c[idx])
        half = self._aabb_h[idx]
        rb = rb[sub]
        inside = dg[sub] <= rb
        # 2. a face plane of the geom's box with both the focal point and the object outside it
        Ol = np.einsum("nji,nj->ni", xmat, O - centre)
        Cl = np.einsum("nji,nj->ni", xmat, C_w - centre)
        sep = ((Ol - half > 0) & (Cl - half > rho_t)) | ((-Ol - half > 0) & (-Cl - half > rho_t))
        cand = ~sep.any(axis=1)
        # 3. the box wholly beyond the object along the line of sight
        ul = np.einsum("nji,j->ni", xmat, u)
        near_proj = (centre - O) @ u - (np.abs(ul) * np.minimum(half, 1e6)).sum(1)
        cand &= ~(near_proj >= dC + rho_t)
        if not cand.any():
            return None
        # image region that the candidates can cover
        r0, r1, c0, c1 = box
        region = np.zeros((r1 - r0, c1 - c0), bool)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        for j in np.flatnonzero(cand):
            if inside[j] or not np.isfinite(rb[j]) or half[j].max() > 1e3:
                region[:] = True
                break
            pts = centre[j] + (signs * half[j]) @ xmat[j].T
            b = self._bbox_points((pts - O) @ R)
            if b is None:
                continue
            rr0, rr1, cc0, cc1 = max(b[0], r0), min(b[1], r1), max(b[2], c0), min(b[3], c1)
            if rr0 < rr1 and cc0 < cc1:
                region[rr0 - r0 : rr1 - r0, cc0 - c0 : cc1 - c0] = True
        need = region[pix_r - r0, pix_c - c0]
        if not need.any():
            return None
        sel = np.flatnonzero(need)
        d_cam = np.stack([self._u[pix_c[sel]], self._v[pix_r[sel]], np.ones(len(sel))], axis=1)
        vec = np.ascontiguousarray((d_cam @ R.T).reshape(-1))
        nray = len(sel)
        hit_id = np.empty(nray, np.int32)
        dist = np.empty(nray)
        cutoff = float(np.max(t[sel]) * np.linalg.norm(d_cam, axis=1).max()) + 1e-3
        mujoco.mj_multiRay(m, data, O, vec, self._groups, 1, self._cam_body[k], hit_id, dist, None, nray, cutoff)
        hidden = np.zeros(len(pix_r), bool)
        hidden[sel] = (hit_id >= 0) & (hit_id != obj.geom) & (dist < t[sel] - 1e-7)
        return hidden

    def _keyed(self, data: mujoco.MjData, k: int, gain: float):
        """[(box, rows, cols, codes)] per coloured object with keyed pixels."""
        if not 0 <= k < len(self.camera_ids):
            raise ValueError(f"camera index must be in [0, {len(self.camera_ids)}), got {k!r}")
        if self._lut is None:
            raise ValueError("keying needs a ColourTable: this FastCameras was built without one")
        O, R = self._pose(data, k)
        out = []
        s = self._shift
        for obj in self._objects:
            fp = self._footprint(data, obj, O, R)
            if fp is None:
                continue
            box, hit, t, P, n, c = fp
            rgb = self._colour(data, obj, O, R, P, n, c, gain)
            idx = ((rgb[:, 0] >> s).astype(np.intp) << (2 * self._bits)) | (
                (rgb[:, 1] >> s).astype(np.intp) << self._bits) | (rgb[:, 2] >> s)
            code = self._lut[idx]
            on = code != 0
            if not on.any():
                continue
            rr, cc = np.nonzero(hit)
            rr = rr[on] + box[0]
            cc = cc[on] + box[2]
            code = code[on]
            hidden = self._occlusion(data, k, obj, O, R, c, box, t[on], rr, cc)
            if hidden is not None:
                vis = ~hidden
                rr, cc, code = rr[vis], cc[vis], code[vis]
                if len(rr) == 0:
                    continue
            out.append((box, rr, cc, code))
        return out

    def codes(self, data: mujoco.MjData, k: int, gain: float = 1.0) -> np.ndarray:
        cm = self.camera_model
        img = np.zeros((cm.height, cm.width), np.uint8)
        for _box, rr, cc, code in self._keyed(data, k, gain):
            img[rr, cc] |= code
        return img

    def analyse(self, data: mujoco.MjData, k: int, gain: float = 1.0) -> FrameContent:
        """Blobs per colour, keyed pixels and edges that camera ``k`` (0-based) would give
        its board (2.3, 3.2.3): same analysis as ``VisionBoard.analyse`` on a render."""
        keyed = self._keyed(data, k, gain)
        names = self.table.names
        p = self.board_params
        if not keyed:
            return FrameContent(blobs={name: () for name in names}, pixels=0, edges=0)
        r0 = min(b[0][0] for b in keyed)
        r1 = max(b[0][1] for b in keyed)
        c0 = min(b[0][2] for b in keyed)
        c1 = max(b[0][3] for b in keyed)
        roi = np.zeros((r1 - r0, c1 - c0), np.uint8)
        for _box, rr, cc, code in keyed:
            roi[rr - r0, cc - c0] |= code
        blobs: dict[str, tuple] = {}
        pixels = edges = 0
        single = len(names) == 1
        for j, name in enumerate(names):
            mask = roi if single else (roi & np.uint8(1 << j))
            n_px = int(np.count_nonzero(mask))
            if n_px == 0:
                blobs[name] = ()
                continue
            blobs[name] = find_blobs(mask, p.max_blobs, p.min_blob_pixels, origin=(r0, c0))
            pixels += n_px
            edges += boundary_length(mask)
        return FrameContent(blobs=blobs, pixels=pixels, edges=edges)



def _orange_table() -> ColourTable:
    """A permissive table: every orange-ish colour (ratio G/R ~0.3-0.5, little blue)."""
    r, g, b = np.meshgrid(np.arange(0, 256, 4), np.arange(0, 256, 4), np.arange(0, 64, 4), indexing="ij")
    rgb = np.stack([r.ravel(), g.ravel(), b.ravel()], 1)
    ok = (rgb[:, 0] > 60) & (rgb[:, 1] > 0.3 * rgb[:, 0]) & (rgb[:, 1] < 0.5 * rgb[:, 0]) & (
        rgb[:, 2] < 0.12 * rgb[:, 0] + 4)
    return ColourTable([ColourHistogram.from_samples("orange", rgb[ok].astype(np.uint8), grow=0)])


def _place(twin: Twin, p_ball, look=None, d_q=(0.0, 0.0)) -> np.ndarray:
    """Ball at p_ball (at rest), both eyes aimed at ``look`` (default the ball), then
    tilt/pan offsets d_q added to both eyes. Returns q_feg."""
    d = twin.data
    qa, va = twin.ix.ball_qpos, twin.ix.ball_qvel
    d.qpos[qa : qa + 3] = p_ball
    d.qpos[qa + 3 : qa + 7] = (1.0, 0.0, 0.0, 0.0)
    d.qvel[va : va + 6] = 0.0
    res = aim(twin.world_to_feg(np.asarray(look if look is not None else p_ball, float)))
    assert res.valid, res.reason
    q = res.q + np.array([d_q[0], d_q[1], d_q[0], d_q[1]])
    for i, g in enumerate(twin.gimbals):
        g.set_q(q[2 * i : 2 * i + 2])
    return q


@pytest.fixture(scope="module")
def twin() -> Twin:
    return Twin()


# --- geometry, no rendering ---------------------------------------------------------


def test_centroid_is_the_pinhole_projection_of_the_ball(twin):
    """The blob's centre of area is geometry.gimbal.project of the ball centre (same
    pin-hole, same pixel convention) and its area that of the projected ellipse."""
    fc = FastCameras(twin.model, twin.ix.feg_cameras, _orange_table(), NO_JITTER)
    rng = np.random.default_rng(3)
    room = twin.config.room
    for _ in range(6):
        p = np.array([rng.uniform(0.8, 2.0), rng.uniform(-0.5, 0.5), rng.uniform(0.8, 1.4)])
        q = _place(twin, p, d_q=rng.uniform(-0.03, 0.03, 2))
        p_feg = twin.world_to_feg(p)
        for k in range(2):
            rr, cc, _rgb = fc.object_pixels(twin.data, k, "ball_geom")
            pr = project(p_feg, q[2 * k], q[2 * k + 1], k + 1, CAM, room.half_baseline)
            assert pr.valid and pr.in_view
            col, row = pr.pixel
            assert abs(cc.mean() - col) < 0.1 and abs(rr.mean() - row) < 0.1
            # ellipse area: (fx r / Z)(fy r / Z) pi, radius shrunk by the rim allowance
            r_ang = math.asin(twin.config.ball.radius / np.linalg.norm(
                twin.data.geom_xpos[twin.ix.ball_geom] - twin.data.cam_xpos[twin.ix.feg_cameras[k]]))
            s = NO_JITTER.edge_shrink_px / math.sqrt(CAM.fx * CAM.fy)
            area = math.pi * CAM.fx * CAM.fy * math.tan(r_ang - s) ** 2
            assert abs(len(rr) - area) < 0.02 * area


def test_calibration_squares_straight_ahead_at_home(twin):
    """At home (3.2.1) each eye sees its own square centred on the image, not the other."""
    fc = FastCameras(twin.model, twin.ix.feg_cameras, _orange_table(), NO_JITTER)
    _place(twin, [1.0, 0.0, 0.2])  # ball out of the way
    for g in twin.gimbals:
        g.set_q([0.0, 0.0])
    for k in range(2):
        content = fc.analyse(twin.data, k)
        blobs = content.blobs["orange"]
        assert len(blobs) == 1
        b = blobs[0]
        assert abs(b.row - CAM.cy) < 0.5 and abs(b.col - CAM.cx) < 0.5
        # a 0.12 m square at 4.85 m: ~36 x 45 px, minus the rim allowance
        side_c = CAM.fx * 0.12 / (3.935 + 0.91)
        side_r = CAM.fy * 0.12 / (3.935 + 0.91)
        assert abs(b.pixels - side_c * side_r) < 0.06 * side_c * side_r
        assert b.aspect == pytest.approx(side_r / side_c, rel=0.05)
        rr, _cc, _ = fc.object_pixels(twin.data, k, ("calib_square2", "calib_square1")[k])
        assert len(rr) == 0


def test_field_of_view_edge_cuts_the_blob(twin):
    """Panning the ball across the window's left edge: the blob shrinks, its centre
    stays inside the window, and past the edge nothing is reported (2.3)."""
    fc = FastCameras(twin.model, twin.ix.feg_cameras, _orange_table(), NO_JITTER)
    p = np.array([1.4, 0.1, 1.0])
    win_c0 = BoardParams().border_cols
    last = None
    seen_partial = False
    for d_pan in np.linspace(-0.05, -0.1, 11):  # negative pan turns toward +x: the ball moves left
        _place(twin, p, d_q=(0.0, d_pan))
        blobs = fc.analyse(twin.data, 0).blobs["orange"]
        n = blobs[0].pixels if blobs else 0
        if last is not None:
            assert n <= last + 0.02 * last  # (quantisation while wholly in view)
        if blobs:
            assert blobs[0].col >= win_c0
            rr, cc, _ = fc.object_pixels(twin.data, 0, "ball_geom")
            seen_partial |= 0 < n < 0.9 * np.pi * (CAM.fx * 0.0325 / 2.5) * (CAM.fy * 0.0325 / 2.5)
        last = n
    assert seen_partial and last == 0


def test_occlusion_by_the_thrower(twin):
    """Behind the thrower's torso the ball is hidden; in the thrower's hand it is cut."""
    fc = FastCameras(twin.model, twin.ix.feg_cameras, _orange_table(), NO_JITTER)
    _place(twin, [2.45, 0.0, 1.1])  # behind the torso (capsule x = 2.2, r = 0.16)
    for k in range(2):
        assert fc.analyse(twin.data, k).pixels == 0
        full = fc.object_pixels(twin.data, k, "ball_geom", visible_only=False)[0]
        assert len(full) > 300
    tw = Twin()
    tw.set_toss(sample_toss(1))
    p = tw.ball_position()
    _place(tw, p)
    for k in range(2):
        full = len(fc.object_pixels(tw.data, k, "ball_geom", visible_only=False)[0])
        seen = len(fc.object_pixels(tw.data, k, "ball_geom")[0])
        assert 0.2 * full < seen < 0.95 * full


def test_lighting_moves_the_centroid_and_gain_is_seeded(twin):
    """With the trained table, part of the ball fails to key in some places (3.4.3), and
    the centroid moves off the projected centre; a gain changes the keyed set."""
    table = train_ball_colour(twin, rendered=False)
    fc = FastCameras(twin.model, twin.ix.feg_cameras, table, NO_JITTER)
    rng = np.random.default_rng(5)
    shifts, fractions = [], []
    for _ in range(20):
        p = np.array([rng.uniform(0.2, 2.2), rng.uniform(-0.9, 0.9), rng.uniform(0.5, 1.6)])
        _place(twin, p)
        rr, cc, _ = fc.object_pixels(twin.data, 0, "ball_geom")
        blobs = fc.analyse(twin.data, 0).blobs["orange"]
        if not blobs or len(rr) == 0:
            continue
        fractions.append(blobs[0].pixels / len(rr))
        shifts.append(math.hypot(blobs[0].row - rr.mean(), blobs[0].col - cc.mean()))
    fractions, shifts = np.array(fractions), np.array(shifts)
    assert fractions.max() > 0.97 and fractions.min() < 0.9
    assert shifts.max() > 1.0  # px: the lit side keys, the shadowed or glaring side not
    darker = fc.analyse(twin.data, 0, gain=0.8).pixels
    assert darker != fc.analyse(twin.data, 0).pixels


def test_geometric_board_times_packets_like_the_vision_board():
    """Same content, same seed: GeometricBoard gives VisionBoard's packets, frame
    counts, dropped fields and arrival times (5.3.2), overruns included."""
    table = ColourTable([ColourHistogram.from_samples("orange", np.array([[255, 120, 20]], np.uint8), grow=0)])
    params = BoardParams(compute_per_pixel_s=1.2e-5)  # big blobs overrun the field
    vb = VisionBoard(1, table, params, np.random.default_rng(11))
    gb = GeometricBoard(1, table.names, params, np.random.default_rng(11))
    rng = np.random.default_rng(2)
    n_missed = 0
    for i in range(40):
        img = np.full((240, 256, 3), (60, 70, 80), np.uint8)
        cv2.circle(img, (int(rng.integers(40, 200)), int(rng.integers(40, 200))), int(rng.integers(3, 30)),
                   (255, 120, 20), -1)
        t = i / 60.0
        content = vb.analyse(img)
        a = vb.process_all(img, t)
        b = gb.process_all(content, t)
        assert (a is None) == (b is None)
        if a is None:
            n_missed += 1
            continue
        assert a == b
    assert n_missed > 0


def test_bad_arguments(twin):
    with pytest.raises(ValueError, match="sphere or a box"):
        FastCameras(twin.model, twin.ix.feg_cameras, _orange_table(), coloured_geoms=("floor",))
    with pytest.raises(ValueError, match="no geom"):
        FastCameras(twin.model, twin.ix.feg_cameras, _orange_table(), coloured_geoms=("nope",))
    fc = FastCameras(twin.model, twin.ix.feg_cameras, None)
    with pytest.raises(ValueError, match="ColourTable"):
        fc.analyse(twin.data, 0)
    fc = FastCameras(twin.model, twin.ix.feg_cameras, _orange_table())
    with pytest.raises(ValueError, match="camera index"):
        fc.analyse(twin.data, 2)
    with pytest.raises(ValueError):
        FastCameraParams(edge_shrink_px=-1.0)
    with pytest.raises(ValueError):
        GeometricBoard(3, ("orange",), BoardParams(), np.random.default_rng(0))


def _same_content(a: FrameContent, b: FrameContent) -> float:
    """Assert equal pixel/edge/blob counts; the largest difference of blob centres,
    angles and aspects."""
    assert (a.pixels, a.edges) == (b.pixels, b.edges)
    assert a.blobs.keys() == b.blobs.keys()
    worst = 0.0
    for name in a.blobs:
        assert len(a.blobs[name]) == len(b.blobs[name])
        for x, y in zip(a.blobs[name], b.blobs[name]):
            assert x.pixels == y.pixels
            worst = max(worst, abs(x.row - y.row), abs(x.col - y.col), abs(x.aspect - y.aspect),
                        abs(math.remainder(x.angle - y.angle, math.pi)))
    return worst


def test_optimised_path_gives_the_reference_packets(twin):
    """Seeded scenes (free flight under bright and dim lights with gains, window edges,
    the thrower's hand: occlusion and a shadow edge, the Talon, hidden, out of view, the
    calibration squares at home), two tables, specular and shadows on and off: the
    optimised path keys the same pixels and gives the same blobs as the original
    implementation, to 1e-9 px."""
    tables = (train_ball_colour(twin, rendered=False), _orange_table())
    variants = (FastCameraParams(), FastCameraParams(gain_jitter_sd=0.0, specular=False),
                FastCameraParams(shadows=False))
    tw = Twin()
    tw.set_toss(sample_toss(1))
    _place(tw, tw.ball_position())
    rng = np.random.default_rng(21)
    worst, n_views, n_cut, n_hidden = 0.0, 0, 0, 0
    for table in tables:
        for params in variants:
            fast = FastCameras(twin.model, twin.ix.feg_cameras, table, params)
            ref = _ReferenceFastCameras(twin.model, twin.ix.feg_cameras, table, params)
            fast2 = FastCameras(tw.model, tw.ix.feg_cameras, table, params)
            ref2 = _ReferenceFastCameras(tw.model, tw.ix.feg_cameras, table, params)
            setups = []
            while len(setups) < 6:
                p = np.array([rng.uniform(-0.3, 2.4), rng.uniform(-1.0, 1.0), rng.uniform(0.3, 2.0)])
                look = p + rng.normal(0.0, 0.04, 3)
                if aim(_to_feg(look)).valid:
                    setups.append(lambda p=p, look=look: _place(twin, p, look))
            setups += [lambda: _place(twin, [1.4, 0.1, 1.0], d_q=(0.0, -0.078)),
                       lambda: _place(twin, [1.4, 0.1, 1.0], d_q=(-0.062, 0.0)),
                       lambda: _talon_scene(twin),
                       lambda: _place(twin, [2.45, 0.0, 1.1]),
                       lambda: _place(twin, [1.4, 0.1, 1.0], look=[1.4, 0.5, 1.0]),
                       lambda: [_place(twin, [1.0, 0.0, 0.2])] + [g.set_q([0.0, 0.0]) for g in twin.gimbals]]
            for setup in setups:
                setup()
                for k in range(2):
                    gain = 1.0 + float(rng.normal(0.0, 0.05))
                    a, b = ref.analyse(twin.data, k, gain), fast.analyse(twin.data, k, gain)
                    worst = max(worst, _same_content(a, b))
                    n_views += 1
                    n_hidden += a.pixels == 0
                    rr = ref.object_pixels(twin.data, k, "ball_geom", gain)[0]
                    n_cut += 0 < a.pixels < 0.9 * len(rr)
                    assert np.array_equal(ref.codes(twin.data, k, gain), fast.codes(twin.data, k, gain))
            for k in range(2):
                a, b = ref2.analyse(tw.data, k), fast2.analyse(tw.data, k)
                assert 0 < a.pixels
                worst = max(worst, _same_content(a, b))
    assert worst < 1e-9
    assert n_cut >= 5 and n_hidden >= 6 and n_views == 144  # cut, hidden and in-view cases all seen


def test_clearance_test_is_conservative(twin):
    """Where ``_clear`` says no geom can come between a point and the ball, the rays of
    the model find none: random segments from the cameras and the lights, many of them
    blocked, never contradict it."""
    fc = FastCameras(twin.model, twin.ix.feg_cameras, _orange_table())
    rng = np.random.default_rng(4)
    m, d = twin.model, twin.data
    g_ball = twin.ix.ball_geom
    obj = next(o for o in fc._objects if o.geom == g_ball)
    groups = np.array(RENDERED, np.uint8)
    gid = np.zeros(1, np.int32)
    n_clear = n_blocked = 0
    others = [g for g in range(m.ngeom) if g != g_ball and m.geom_type[g] != 0 and m.geom_group[g] < 3]
    for i in range(150):
        _place(twin, [rng.uniform(-0.5, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(0.05, 2.4)],
               look=[1.2, 0.0, 1.0])
        mujoco.mj_forward(m, d)
        if i % 2:  # just behind a random geom as seen from camera 1 or light 0: often blocked
            g = others[int(rng.integers(len(others)))]
            A = np.array(d.cam_xpos[twin.ix.feg_cameras[0]] if i % 4 == 1 else d.light_xpos[0])
            u = d.geom_xpos[g] - A
            p = d.geom_xpos[g] + u / np.linalg.norm(u) * (m.geom_rbound[g] * rng.uniform(0.0, 1.2) + 0.04)
            _place(twin, np.clip(p, [-2.3, -3.8, 0.04], [3.8, 3.8, 2.5]), look=[1.2, 0.0, 1.0])
            mujoco.mj_forward(m, d)
        C = np.array(d.geom_xpos[g_ball])
        for key, A, gset, body in (
            (("cam", 0), np.array(d.cam_xpos[twin.ix.feg_cameras[0]]), fc._occ_pre[0][g_ball], fc._cam_body[0]),
            (("light", 0), np.array(d.light_xpos[0]), fc._shadow_pre[g_ball], -1),
        ):
            clear = fc._clear(d, A, C, gset, key)
            # rays toward the centre and the sphere's rim, as the per-pixel model casts them
            hit = False
            for off in np.vstack([np.zeros(3), rng.normal(size=(6, 3))]):
                pt = C + 0.999 * obj_radius(m, g_ball) * off / max(np.linalg.norm(off), 1e-12)
                dist = mujoco.mj_ray(m, d, A, pt - A, groups, 1, body, gid)
                hit |= dist >= 0 and int(gid[0]) != g_ball and dist < 1.0 - 1e-6
            assert not (clear and hit), key
            n_clear += clear
            n_blocked += hit
    assert n_clear > 50 and n_blocked > 30


def obj_radius(m, g) -> float:
    return float(m.geom_size[g, 0])


# --- against the rendered path ---------------------------------------------------------


def _renderer_or_skip(twin):
    try:
        from activecatch.sim.render import FegCameras

        return FegCameras(twin.model, twin.ix.feg_cameras)
    except Exception as exc:  # no OpenGL here: the geometric tests above still run
        pytest.skip(f"no MuJoCo rendering available: {exc}")


def _scenes():
    """(name, setup(twin) -> Twin) of the compared scenes, seeded."""
    rng = np.random.default_rng(7)
    scenes = []
    # seeded positions in view of both eyes: under the lights and in the dim corners
    while len(scenes) < 10:
        p = np.array([rng.uniform(-0.2, 2.2), rng.uniform(-0.9, 0.9), rng.uniform(0.4, 1.9)])
        look = p + rng.normal(0.0, 0.03, 3)
        if not aim(_to_feg(look)).valid:
            continue
        scenes.append((f"free {len(scenes)}", lambda tw, p=p, look=look: _place(tw, p, look)))
    # the window's edges: left, right, top
    for name, dq in (("edge left", (0.0, -0.078)), ("edge right", (0.0, 0.078)), ("edge top", (-0.062, 0.0))):
        scenes.append((name, lambda tw, dq=dq: _place(tw, [1.4, 0.1, 1.0], d_q=dq)))
    return scenes


def _to_feg(p_world):
    room = DEFAULT.room
    return room.R_world_feg.T @ (np.asarray(p_world, float) - room.p_world_feg)


def _talon_scene(tw: Twin) -> None:
    """The ball just behind the Talon's palm as camera 1 sees it."""
    mujoco.mj_forward(tw.model, tw.data)
    g = mujoco.mj_name2id(tw.model, mujoco.mjtObj.mjOBJ_GEOM, "talon_palm_plate")
    palm = tw.data.geom_xpos[g].copy()
    cam1 = tw.data.cam_xpos[tw.ix.feg_cameras[0]].copy()
    u = (palm - cam1) / np.linalg.norm(palm - cam1)
    offset = np.cross(u, [0.0, 0.0, 1.0])
    offset /= np.linalg.norm(offset)
    _place(tw, palm + 0.12 * u + 0.03 * offset, look=palm)


@pytest.fixture(scope="module")
def compared(twin):
    """Both paths on every scene: per scene and camera (rendered content, fast content,
    full footprint size)."""
    cams = _renderer_or_skip(twin)
    table = train_ball_colour(twin, rendered=True)
    board = VisionBoard(1, table, BoardParams(), np.random.default_rng(0))
    fc = FastCameras(twin.model, twin.ix.feg_cameras, table, NO_JITTER)
    out = {}

    def run(name, tw):
        frames = cams.capture(tw.data)
        for k in range(2):
            full = len(fc.object_pixels(tw.data, k, "ball_geom", visible_only=False)[0])
            out[(name, k)] = (board.analyse(frames[k].image), fc.analyse(tw.data, k), full)

    try:
        for name, setup in _scenes():
            setup(twin)
            run(name, twin)
        tw = Twin()
        tw.set_toss(sample_toss(1))
        _place(tw, tw.ball_position())
        run("thrower's hand", tw)
        _talon_scene(twin)
        run("talon", twin)
        _place(twin, [2.45, 0.0, 1.1])
        run("hidden", twin)
        _place(twin, [1.4, 0.1, 1.0], look=[1.4, 0.5, 1.0])
        run("out of view", twin)
    finally:
        cams.close()
    return table, out


def test_trained_tables_agree(twin, compared):
    """The predicted-colour training keys nearly the same RGB bins as the rendered one."""
    table, _ = compared
    geo = train_ball_colour(twin, rendered=False)
    a, b = table.histograms[0].in_bins, geo.histograms[0].in_bins
    assert (a ^ b).sum() <= 0.1 * a.sum()


def test_paths_agree_on_blobs(compared):
    _, out = compared
    d_centroid, ratio, rows = [], [], []
    for (name, k), (ren, fast, full) in out.items():
        br, bf = ren.blobs["orange"], fast.blobs["orange"]
        if name in ("hidden", "out of view"):
            assert br == () and bf == (), name
            continue
        assert br and bf, (name, k)
        a, b = br[0], bf[0]
        d = math.hypot(a.row - b.row, a.col - b.col)
        d_centroid.append(d)
        ratio.append(b.pixels / a.pixels)
        rows.append(f"  {name:15s} cam{k + 1}: rendered {a.pixels:5d} px ({a.row:6.2f}, {a.col:6.2f}) "
                    f"fast {b.pixels:5d} px ({b.row:6.2f}, {b.col:6.2f})  d = {d:.3f} px  "
                    f"keyed {a.pixels / max(full, 1):.2f} of the footprint")
        assert abs(b.pixels - a.pixels) <= max(15, 0.04 * a.pixels), (name, k)
        assert b.aspect == pytest.approx(a.aspect, abs=0.06), (name, k)
    d_centroid = np.array(d_centroid)
    med, p95, mx = np.median(d_centroid), np.percentile(d_centroid, 95), d_centroid.max()
    print("\nfast vs rendered path, largest blob, %d camera views:" % len(d_centroid))
    print("\n".join(rows))
    print(f"centroid difference: median {med:.3f} px, p95 {p95:.3f} px, max {mx:.3f} px; "
          f"pixel-count ratio fast/rendered {np.min(ratio):.3f}..{np.max(ratio):.3f}")
    assert med < 0.3 and p95 < 1.0 and mx < 1.5


def test_lighting_cuts_agree(compared):
    """Where the rendered ball keys only partly (dim or glaring, 3.4.3), the fast path
    keys the same fraction."""
    _, out = compared
    cut = 0
    for (name, k), (ren, fast, full) in out.items():
        if not name.startswith("free") or not ren.blobs["orange"]:
            continue
        f_r = ren.blobs["orange"][0].pixels / full
        f_f = fast.blobs["orange"][0].pixels / full
        assert abs(f_r - f_f) < 0.03, (name, k)
        cut += f_r < 0.9
    assert cut >= 2


def test_partial_occlusion_agrees(compared):
    _, out = compared
    for name in ("thrower's hand", "talon"):
        for k in range(2):
            ren, fast, full = out[(name, k)]
            if k == 0 or name == "thrower's hand":
                assert ren.blobs["orange"][0].pixels < 0.95 * full, (name, k)
            assert ren.pixels == pytest.approx(fast.pixels, rel=0.05, abs=15)
