"""Floor objects of the grasp-and-sort experiment (sim.objects, 3.5)."""

import math

import numpy as np
import pytest

from activecatch.config import DEFAULT
from activecatch.sim import objects as so
from activecatch.sim.twin import Twin


def _objs(seed=0, n=15):
    return so.sample_objects(np.random.default_rng(seed), n)


def test_sampling_is_seeded_and_apart_within_reach():
    a, b = _objs(3), _objs(3)
    assert a == b
    assert a != _objs(4)
    room = DEFAULT.room
    for i, o in enumerate(a):
        p = room.world_to_wam(o.p_world)
        r = math.hypot(p[0], p[1])
        assert so.RADIUS_RANGE[0] - 1e-9 <= r <= so.RADIUS_RANGE[1] + 1e-9
        assert p[0] < 0.0  # the thrower's side is WAM -x
        assert abs(o.p_world[2] - o.height) < 1e-12
        assert so.MASS_RANGE[0] <= o.mass <= so.MASS_RANGE[1]
        for q in a[i + 1 :]:
            d = math.dist(o.p_world[:2], q.p_world[:2])
            assert d > o.footprint_radius + q.footprint_radius + so.CLEARANCE
    assert {o.kind for o in a} == set(so.KINDS)
    assert any(o.heavy for o in a) and not all(o.heavy for o in a)


def test_bad_count_raises():
    with pytest.raises(ValueError):
        so.sample_objects(np.random.default_rng(0), 0)


def test_top_view_aspect_matches_second_moments():
    # sqrt of the ratio of principal second moments of a sampled l x w rectangle (2.3)
    o = so.FloorObject("o", "rod", (0.08, 0.02, 0.02), 0.1, (0.0, 0.0, 0.02), 0.3)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (200_000, 2)) * [o.size[0], o.size[1]]
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    pts = pts @ np.array([[c, s], [-s, c]])
    ev, vec = np.linalg.eigh(np.cov(pts.T))
    assert math.sqrt(ev[1] / ev[0]) == pytest.approx(o.top_view_aspect(), rel=0.01)
    assert abs(abs(vec[:, 1] @ o.axis_world()[:2]) - 1.0) < 1e-3
    ball = so.FloorObject("b", "ball", (0.03,), 0.1, (0.0, 0.0, 0.03), 0.0)
    assert ball.top_view_aspect() == 1.0


def test_model_holds_the_objects_at_rest_on_the_floor():
    objs = _objs(1, 6)
    m = so.build_model(objs)
    ix = so.ObjectIndex(m, objs)
    for o in objs:
        assert m.body_mass[ix.body[o.name]] == pytest.approx(o.mass)
        g = ix.geom[o.name]
        assert np.allclose(m.geom_size[g][: len(o.size)], o.size)
    assert m.neq == 0  # no welds anywhere: grasps are contact physics
    tw = Twin(model=m)
    tw.loop.run_until(0.3)
    for o in objs:
        assert np.linalg.norm(ix.position(tw.data, o.name) - o.p_world) < 2e-3
