"""The closed-form many-ray tests of sim.geom_rays against MuJoCo's own mju_rayGeom."""

import mujoco
import numpy as np
import pytest

from activecatch.sim import geom_rays as gr

KINDS = {
    "sphere": (gr.SPHERE, (0.045, 0.0, 0.0)),
    "capsule": (gr.CAPSULE, (0.035, 0.105, 0.0)),
    "ellipsoid": (gr.ELLIPSOID, (0.03, 0.05, 0.08)),
    "cylinder": (gr.CYLINDER, (0.034, 0.045, 0.0)),
    "box": (gr.BOX, (0.004, 0.015, 0.042)),
    "plane": (gr.PLANE, (4.0, 4.0, 0.1)),
    "infinite plane": (gr.PLANE, (0.0, 0.0, 0.1)),
}


def _random_pose(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    return rng.normal(0.0, 0.05, 3), mat


@pytest.mark.parametrize("name", sorted(KINDS))
def test_ray_distances_match_mujoco(name):
    """Rays from points around the geom, aimed near it (hits, misses, grazes, rays
    from inside): the same hit or miss as mju_rayGeom and the same distance."""
    kind, size = KINDS[name]
    size = np.array(size)
    rng = np.random.default_rng(7)
    n_hit = 0
    for _ in range(20):
        pos, mat = _random_pose(rng)
        pnt = pos + rng.normal(0.0, 0.3, 3) * (rng.random() < 0.9)  # sometimes inside
        target = pos + rng.normal(0.0, 0.06, (300, 3))
        vec = (target - pnt) * rng.uniform(0.2, 3.0, (300, 1))
        got = gr.ray_geom(kind, size, pos, mat, pnt, vec)
        want = np.array([mujoco.mju_rayGeom(pos, mat, size, pnt, v, kind) for v in vec])
        assert np.array_equal(got < 0, want < 0)
        hit = want >= 0
        n_hit += int(hit.sum())
        np.testing.assert_allclose(got[hit], want[hit], rtol=1e-12, atol=1e-15)
    assert n_hit > 300  # the test really exercised hits


def test_unsupported_type_is_refused():
    with pytest.raises(ValueError, match="closed-form"):
        gr.ray_geom(int(mujoco.mjtGeom.mjGEOM_MESH), (1, 1, 1), np.zeros(3), np.eye(3).ravel(),
                    np.ones(3), np.ones((2, 3)))
