"""Searching (3.4.1, Fig. 3-10): floor search found / obstructed / no object, general search."""

import math

import mujoco
import numpy as np
import pytest

from activecatch.behaviours.search import (
    FOUND,
    GENERAL,
    NO_OBJECT,
    OBSTRUCTED,
    SearchParams,
    SearchRegion,
    _Ramp,
    max_scan_speed,
    run_search,
)
from activecatch.config import DEFAULT
from activecatch.experiments.delay import build_eye_rig
from activecatch.sim.scene import SCENE_XML
from activecatch.sim.twin import Twin

R = DEFAULT.ball.radius
BALL = (1.4, 0.0, R)  # world: 2.31 m ahead of the eyes on the floor
REGION = SearchRegion((-0.9, -0.6), (-0.1, 0.35), (-0.35, 0.1))


def _search(ball_world, twin=None, mode="floor"):
    rig = build_eye_rig(0, twin=twin, ball_world=ball_world)
    for g in rig.gimbals:
        g.set_q([-0.6, 0.0])
    res, search = run_search(rig.twin.loop, rig.link, rig.gimbals, REGION, mode, gravity=rig.gravity)
    return rig, res, search


def test_floor_search_finds_the_ball():
    rig, res, search = _search(BALL)
    assert res.status == FOUND
    p_true = rig.twin.world_to_feg(BALL)
    assert np.linalg.norm(res.p_feg - p_true) < 0.03
    assert abs(res.p_feg[2] - search.floor_z) < SearchParams().z_tolerance
    assert res.perturbations_used == 0 and not res.timed_out
    # the states went scan -> acquire -> second camera -> found
    states = [s[1] for s in search.trace]
    for st in ("scan", "acquire", "second_scan", "second_acquire"):
        assert st in states


def test_general_search_finds_the_ball():
    rig, res, _ = _search(BALL, mode=GENERAL)
    assert res.status == FOUND
    assert np.linalg.norm(res.p_feg - rig.twin.world_to_feg(BALL)) < 0.03


def test_empty_region_is_no_object():
    # the ball lies on the floor 1.5 m to the side: outside the region's pans
    _, res, search = _search((1.4, 1.5, R))
    assert res.status == NO_OBJECT and not res.timed_out
    assert res.p_feg is None
    # every scan line was swept: the tilt covered the region
    tilts = np.array([s[2] for s in search.trace])
    assert tilts.min() < REGION.tilt[0] + 0.01 and tilts.max() > REGION.tilt[1] - 0.01


def _occluded_twin() -> Twin:
    """The scene with a grey box on camera 2's line of sight to BALL (30 % of the way)."""
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    g = spec.worldbody.add_geom()
    g.name = "occluder"
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = [0.2, 0.2, 0.2]
    cam2 = np.array([-0.91, 0.41275, 2.13])
    g.pos = (cam2 + 0.3 * (np.array(BALL) - cam2)).tolist()
    g.contype, g.conaffinity = 0, 0
    g.rgba = [0.3, 0.3, 0.3, 1.0]
    return Twin(model=spec.compile())


def test_blocked_camera_is_obstructed():
    rig, res, search = _search(BALL, twin=_occluded_twin())
    assert res.status == OBSTRUCTED
    assert res.first_camera == 1
    assert res.perturbations_used == len(SearchParams().perturbations)
    # the point is camera 1's line of sight met with the floor: near the ball
    p_true = rig.twin.world_to_feg(BALL)
    assert res.p_feg[2] == pytest.approx(search.floor_z)
    assert np.linalg.norm(res.p_feg - p_true) < 0.05
    # camera 2 was servoed to the angles that look at that point
    q2 = rig.gimbals[1].true_q()
    from activecatch.geometry.stereo import aim

    assert np.max(np.abs(q2 - aim(p_true).q[2:])) < 0.02


def test_ramp_is_rest_to_rest():
    r = _Ramp(0.2, -0.5, 1.0, 1.5, 40.0)
    assert r.at(1.0) == pytest.approx((0.2, 0.0))
    assert r.at(1.0 + r.T) == pytest.approx((-0.5, 0.0))
    # the peak speed is the cap, the duration that of a trapezoid
    ts = np.linspace(1.0, 1.0 + r.T, 2001)
    v = np.array([r.at(t)[1] for t in ts])
    assert np.min(v) == pytest.approx(-1.5, rel=1e-3)
    assert r.T == pytest.approx(0.7 / 1.5 + 1.5 / 40.0)
    # velocity is the derivative of position
    q = np.array([r.at(t)[0] for t in ts])
    assert np.allclose(np.gradient(q, ts)[5:-5], v[5:-5], atol=0.05)


def test_scan_speed_rule():
    # 230 usable columns / fx, less the ball's diameter at 2 m, over two fields at 60 Hz
    width = 230 / DEFAULT.camera.fx
    expect = (width - 2 * math.asin(R / 2.0)) * 60.0 / 2
    assert max_scan_speed(2.0) == pytest.approx(expect)
    assert max_scan_speed(1.0) < max_scan_speed(2.0)
    with pytest.raises(ValueError):
        SearchParams(pan_speed=10.0)
    with pytest.raises(ValueError):
        SearchRegion((-0.5, -0.9), (0, 0.1), (0, 0.1))
    with pytest.raises(ValueError):
        SearchRegion((-0.5, 0.0), (0, 1.0), (0, 0.1))


def test_an_ignored_floor_point_is_not_found():
    # the same ball as test_floor_search_finds_the_ball, its place on the ignore list (3.5:
    # an object given up on): the raster passes over it and ends with nothing found
    rig = build_eye_rig(0, ball_world=BALL)
    for g in rig.gimbals:
        g.set_q([-0.6, 0.0])
    p_feg = rig.twin.world_to_feg(BALL)
    params = SearchParams(follow_nearest=True)
    res, search = run_search(rig.twin.loop, rig.link, rig.gimbals, REGION, "floor", params, gravity=rig.gravity,
                             ignore_points_feg=[p_feg])
    assert res.status == NO_OBJECT and not res.timed_out
    assert "acquire" not in {s[1] for s in search.trace}
