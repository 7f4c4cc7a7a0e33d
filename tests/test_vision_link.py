"""The twin's vision link (sim/vision_link.py): rates, latency, overruns, determinism, both paths."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from activecatch.geometry.stereo import aim
from activecatch.hw.interfaces import VisionLink
from activecatch.sim.twin import Twin
from activecatch.sim.fast_camera import FastCameras
from activecatch.sim.vision_link import TrainingPose, TwinVisionLink, train_ball_colour, volume_training_poses
from activecatch.vision import BoardParams

FIELD = 1.0 / 60.0


def _twin_looking_at_ball(p=(1.2, 0.1, 1.1)) -> Twin:
    tw = Twin()
    d = tw.data
    qa = tw.ix.ball_qpos
    d.qpos[qa : qa + 3] = p
    q = aim(tw.world_to_feg(np.asarray(p, float))).q
    for i, g in enumerate(tw.gimbals):
        g.set_q(q[2 * i : 2 * i + 2])
    # a still scene for these timing tests: no gravity (nothing is driven)
    tw.model.opt.gravity[:] = 0.0
    return tw


@pytest.fixture(scope="module")
def table():
    return train_ball_colour(Twin(), rendered=False)


def _run(link: TwinVisionLink, t_end: float, receive_hz: float = 400.0):
    """Attach the link to its twin's loop and poll it like the eye controller would."""
    got = []
    polls = []
    link.attach(link.twin.loop)

    def poll(t):
        new = link.receive(t)
        polls.append((t, new))
        got.extend(new)

    link.twin.loop.add_block("poll", receive_hz, poll)
    link.twin.loop.run_until(t_end)
    return got, polls


def test_sixty_hertz_and_latency(table):
    tw = _twin_looking_at_ball()
    link = TwinVisionLink(tw, "fast", colour_table=table, seed=1)
    assert isinstance(link, VisionLink)
    got, polls = _run(link, 1.0)
    for cam in (1, 2):
        pk = [p for p in got if p.camera == cam]
        assert 55 <= len(pk) <= 60
        caps = np.array([p.t_capture for p in pk])
        # fields are taken at 60 Hz on the 2 kHz ticks
        assert np.all(np.abs(np.diff(caps) - FIELD) < 1e-3)
        assert [p.frame_count for p in pk] == list(range(len(pk)))
        lat = np.array([p.latency for p in pk])
        assert 0.030 < lat.mean() < 0.040  # ~0.035 s (3.4.3)
        assert lat.std() < 0.002
        assert all(p.largest is not None and p.largest.pixels > 100 for p in pk)
    # received once each, oldest arrival first, never before arrival
    assert len({id(p) for p in got}) == len(got) == link.packets_sent - len(link._line)
    arrivals = [p.t_arrival for p in got]
    assert arrivals == sorted(arrivals)
    for t, new in polls:
        assert all(p.t_arrival <= t + 1e-12 for p in new)
    # both cameras' fields are synchronised
    c1 = [p.t_capture for p in got if p.camera == 1]
    c2 = [p.t_capture for p in got if p.camera == 2]
    assert c1[:50] == c2[:50]


def test_overrun_drops_to_thirty_hertz(table):
    """Work above one field period makes the board miss every other field (5.3.2)."""
    tw = _twin_looking_at_ball()
    params = BoardParams(compute_base_s=0.020)
    link = TwinVisionLink(tw, "fast", colour_table=table, board_params=params, seed=0)
    got, _ = _run(link, 1.0)
    pk = [p for p in got if p.camera == 1]
    assert 25 <= len(pk) <= 30
    frames = np.array([p.frame_count for p in pk])
    assert np.all(np.diff(frames) == 2)
    assert np.allclose(np.diff([p.t_capture for p in pk]), 2 * FIELD, atol=1e-3)


def test_nothing_seen_gives_empty_packets(table):
    tw = _twin_looking_at_ball()
    for g in tw.gimbals:  # look at the floor, away from the ball and the squares
        g.set_q([-0.8, 0.3])
    link = TwinVisionLink(tw, "fast", colour_table=table, seed=0)
    made = link.capture(0.0)
    assert len(made) == 2 and all(p.blobs == () for p in made)
    assert link.receive(0.0) == []
    assert len(link.receive(0.1)) == 2


def test_same_seed_same_packets(table):
    streams = []
    for seed in (3, 3, 4):
        tw = _twin_looking_at_ball()
        link = TwinVisionLink(tw, "fast", colour_table=table, seed=seed)
        got, _ = _run(link, 0.3)
        streams.append([(p.camera, p.frame_count, p.t_arrival, p.blobs) for p in got])
    assert streams[0] == streams[1]
    assert [s[2] for s in streams[0]] != [s[2] for s in streams[2]]


def test_rendered_link_matches_fast_link():
    """Six fields through both paths: same fields, blobs within a fraction of a pixel,
    arrival times within the work that a few extra edge pixels cost."""
    tw_r = _twin_looking_at_ball()
    try:
        link_r = TwinVisionLink(tw_r, "rendered", seed=5)
    except Exception as exc:
        pytest.skip(f"no MuJoCo rendering available: {exc}")
    tw_f = _twin_looking_at_ball()
    link_f = TwinVisionLink(tw_f, "fast", colour_table=link_r.colour_table, seed=5)
    try:
        for i in range(6):
            t = i * FIELD
            a, b = link_r.capture(t), link_f.capture(t)
            assert [(p.camera, p.frame_count, p.t_capture) for p in a] == [
                (p.camera, p.frame_count, p.t_capture) for p in b]
            for pa, pb in zip(a, b):
                ba, bb = pa.largest, pb.largest
                assert abs(ba.row - bb.row) < 0.5 and abs(ba.col - bb.col) < 0.5
                assert abs(ba.pixels - bb.pixels) <= max(15, 0.04 * ba.pixels)
                assert abs(pa.t_arrival - pb.t_arrival) < 1.0e-3
        ra = link_r.receive(1.0)
        rb = link_f.receive(1.0)
        assert len(ra) == len(rb) == 12
    finally:
        link_r.close()


def test_bad_arguments(table):
    tw = Twin()
    with pytest.raises(ValueError, match="path"):
        TwinVisionLink(tw, "magic", colour_table=table)
    with pytest.raises(ValueError, match="board_params"):
        TwinVisionLink(tw, "fast", colour_table=table, board_params={"x": 1})


def test_training_leaves_the_twin_alone():
    tw = _twin_looking_at_ball()
    qpos, time = tw.data.qpos.copy(), tw.data.time
    table = train_ball_colour(tw, rendered=False)
    assert np.array_equal(tw.data.qpos, qpos) and tw.data.time == time
    assert table.names == ("orange",) and table.histograms[0].in_bins.sum() > 50


def _ball_view(tw: Twin, p_world) -> None:
    """Hold the ball at ``p_world`` with both eyes on it."""
    d = tw.data
    qa = tw.ix.ball_qpos
    d.qpos[qa : qa + 3] = p_world
    q = aim(tw.world_to_feg(np.asarray(p_world, float)), limits=None).q
    for i in range(2):
        d.qpos[tw.ix.feg_qpos[i]] = q[2 * i : 2 * i + 2]
    mujoco.mj_forward(tw.model, d)


def test_volume_training_keys_the_sides_the_one_pose_training_drops():
    """Near the catch region the lights make one side of the ball brighter than the trained
    middle (3.4.3, 5.3.2): trained at one pose, a quarter of it drops out; trained over the
    flight, all of it keys."""
    tw = Twin()
    one = train_ball_colour(tw, rendered=False).histograms[0]
    volume = train_ball_colour(tw, rendered=False, pose=volume_training_poses(tw.config.room), cameras=(0, 1))
    fc = FastCameras(tw.model, tw.ix.feg_cameras, None)
    _ball_view(tw, (0.6, -0.4, 0.7))  # not one of the training points
    for k in (0, 1):
        _, _, rgb = fc.object_pixels(tw.data, k, "ball_geom")
        assert len(rgb) > 1000
        assert one.contains(rgb).mean() < 0.85
        assert volume.histograms[0].contains(rgb).mean() == 1.0


def test_training_samples_add_up_over_poses_and_cameras():
    tw = Twin()
    poses = volume_training_poses(tw.config.room)[:2]

    def counts(pose, cameras):
        return train_ball_colour(tw, rendered=False, pose=pose, cameras=cameras).histograms[0].counts

    both = counts(poses, (0, 1))
    parts = sum(counts(p, (k,)) for p in poses for k in (0, 1))
    assert np.array_equal(both, parts) and both.sum() > 1000
    assert TrainingPose.at(tw.config.room, (0.6, -0.4, 0.7)).ball_position(tw) == pytest.approx((0.6, -0.4, 0.7))


@pytest.mark.parametrize("kw, match", [({"pose": ()}, "at least one pose"), ({"cameras": (2,)}, "cameras"),
                                       ({"cameras": ()}, "cameras")])
def test_training_refuses_bad_input(kw, match):
    with pytest.raises(ValueError, match=match):
        train_ball_colour(Twin(), rendered=False, **kw)


def test_volume_training_keys_nothing_new_in_the_rendered_room():
    """The colours the volume training adds are the ball's own: a render of the room with the
    ball out of sight keys the same pixels (the calibration squares) with either table."""
    tw = Twin()
    one = train_ball_colour(tw, rendered=True)
    volume = train_ball_colour(tw, rendered=True, pose=volume_training_poses(tw.config.room), cameras=(0, 1))
    from activecatch.sim.render import FegCameras

    cams = FegCameras(tw.model, tw.ix.feg_cameras)
    try:
        for p in ((1.5, 0.0, 0.05), (0.6, 0.4, 0.05), (2.0, -0.8, 1.0), (3.0, 0.5, 2.0), (0.2, 0.0, 0.9)):
            _ball_view(tw, p)
            tw.data.qpos[tw.ix.ball_qpos + 2] = -5.0  # under the floor
            mujoco.mj_forward(tw.model, tw.data)
            for frame in cams.capture(tw.data):
                assert np.array_equal(one.codes(frame.image) > 0, volume.codes(frame.image) > 0)
    finally:
        cams.close()


def test_volume_training_keys_everything_the_one_pose_training_keys():
    tw = Twin()
    one = train_ball_colour(tw, rendered=False).histograms[0].in_bins
    volume = train_ball_colour(tw, rendered=False, pose=volume_training_poses(tw.config.room), cameras=(0, 1))
    assert np.all(volume.histograms[0].in_bins[one]) and volume.histograms[0].in_bins.sum() > one.sum()
