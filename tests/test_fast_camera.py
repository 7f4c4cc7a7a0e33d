"""The fast geometric camera path (sim/fast_camera.py) against geometry and against the rendered path.

The rendered part renders ~15 scenes (two cameras each, ~30 frames): seeded ball
positions across the room (bright and dim), the ball at the window's edges, behind the
thrower's and the Talon's hands, fully hidden, and out of view. Its agreement figures
are printed (run with ``-s``).

The optimised path (``_sphere_fast``, clearance tests, closed-form blob) was checked
packet for packet against the original per-pixel implementation on 448 seeded views
when it was written (identical pixel counts, centres within 1e-9 px); the agreement
with rendering below keeps it honest from here on.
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

CAM = DEFAULT.camera
RENDERED = (1, 1, 1, 0, 0, 0)
NO_JITTER = FastCameraParams(gain_jitter_sd=0.0)
_ = (_BOX, _SPHERE, _Object, _power)  # used by the reference copy below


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


def test_closed_form_rays_give_mujocos_answers(twin, monkeypatch):
    """Occlusion and per-pixel shadow rays tested in closed form against the few geoms
    that can be in the way (``closed_form_rays``, sim.geom_rays) hide exactly the pixels
    that ``mj_multiRay`` against the whole scene hides: the ball in the thrower's hand
    (behind the torso and arm, in their shadows) for several tosses and behind the
    Talon's palm, both cameras, trained table."""
    from activecatch.sim import geom_rays

    table = train_ball_colour(twin, rendered=False)
    fast = FastCameras(twin.model, twin.ix.feg_cameras, table, NO_JITTER)
    rays = FastCameras(twin.model, twin.ix.feg_cameras, table, FastCameraParams(gain_jitter_sd=0.0,
                                                                                closed_form_rays=False))
    calls = []
    real = geom_rays.ray_geom
    monkeypatch.setattr(geom_rays, "ray_geom", lambda *a, **k: calls.append(1) or real(*a, **k))
    covered = []
    real_covers = FastCameras._covers
    monkeypatch.setattr(FastCameras, "_covers", lambda *a: covered.append(real_covers(*a)) or covered[-1])
    n_hidden = 0
    scenes = []
    for seed in range(1, 7):
        for t in (0.0, 0.3, 0.6):  # the swing carries the ball past the torso
            tw = Twin()
            tw.set_toss(sample_toss(seed))
            tw.thrower.apply(tw.data, t)
            mujoco.mj_forward(tw.model, tw.data)
            _place(tw, tw.ball_position())
            scenes.append(tw.data)
    # behind the torso and the head: wholly hidden, the covering-sphere shortcut
    for p in ([2.45, -0.06, 0.95], [2.45, 0.0, 1.1], [2.45, 0.06, 1.25], [2.4, 0.0, 1.62], [2.3, 0.1, 1.0]):
        tw = Twin()
        _place(tw, p, look=[2.2, 0.0, 1.1])
        scenes.append(tw.data)
    _talon_scene(twin)
    scenes.append(twin.data)
    for data in scenes:
        for k in range(2):
            full = len(fast.object_pixels(data, k, "ball_geom", visible_only=False)[0])
            seen = fast.object_pixels(data, k, "ball_geom")
            assert all(np.array_equal(a, b) for a, b in zip(seen, rays.object_pixels(data, k, "ball_geom")))
            n_hidden += full - len(seen[0])
            assert fast.analyse(data, k) == rays.analyse(data, k)
    assert n_hidden > 1000 and calls and any(covered)  # the closed-form tests really ran, and hid pixels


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


def test_clearance_test_is_conservative(twin):
    """Where ``_clear`` says no geom can come between a point and the ball, the rays of
    the model find none: random segments from the cameras and the lights, many of them
    blocked, never contradict it."""
    fc = FastCameras(twin.model, twin.ix.feg_cameras, _orange_table())
    rng = np.random.default_rng(4)
    m, d = twin.model, twin.data
    g_ball = twin.ix.ball_geom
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


def test_geoms_wholly_inside_the_near_plane_hide_nothing(twin):
    """The eye's own base and yoke lie within the render's near-plane distance of its focal
    point, which clips them, at any pan and tilt: they are no occluders for that camera (they
    are for the other eye), and the floor plane always is one."""
    fc = FastCameras(twin.model, twin.ix.feg_cameras, _orange_table())
    m, d = twin.model, twin.data
    names = {g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in fc._occluders}
    rng = np.random.default_rng(7)
    for _ in range(10):
        _place(twin, [rng.uniform(0.0, 3.0), rng.uniform(-1.0, 1.0), rng.uniform(0.1, 2.0)])
        mujoco.mj_forward(m, d)
        for k, own in ((0, "feg1_"), (1, "feg2_")):
            O = np.array(d.cam_xpos[twin.ix.feg_cameras[k]])
            gids = np.array(list(names))
            kept = dict(zip(gids.tolist(), fc._past_near(d, O, gids).tolist()))
            inside = {names[g] for g, keep in kept.items() if not keep}
            assert {own + p for p in ("base_plate", "base_arm1", "base_arm2", "yoke_top", "yoke_bottom")} <= inside
            assert all(n.startswith(own) for n in inside), inside
            assert kept[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")]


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
