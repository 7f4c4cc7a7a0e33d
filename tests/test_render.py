"""Rendered FEG images: an eye aimed at the ball sees it where it projects."""

import mujoco
import numpy as np
import pytest

from activecatch.config import DEFAULT
from activecatch.geometry.gimbal import project
from activecatch.geometry.stereo import aim
from activecatch.sim.render import FegCameras, VideoRecorder
from activecatch.sim.twin import Twin


def orange(image):
    r, g, b = (image[..., k].astype(int) for k in range(3))
    return (r > 120) & (r > 2 * g) & (g > b)


@pytest.fixture(scope="module")
def twin_and_cameras():
    twin = Twin()
    cams = FegCameras(twin.model, twin.ix.feg_cameras)
    yield twin, cams
    cams.close()


@pytest.mark.parametrize("p_world, aim_offset", [
    ((0.5, 0.2, 0.9), (0.0, 0.0, 0.0)),
    ((1.2, -0.4, 0.4), (0.03, 0.0, 0.02)),
    ((0.3, 0.5, 1.3), (-0.02, 0.04, 0.0)),
])
def test_eye_aimed_at_ball_sees_orange_where_it_projects(twin_and_cameras, p_world, aim_offset):
    twin, cams = twin_and_cameras
    p_world = np.array(p_world)
    qa = twin.ix.ball_qpos
    twin.data.qpos[qa : qa + 3] = p_world
    q = aim(twin.world_to_feg(p_world + np.array(aim_offset))).q
    for i in range(2):
        twin.gimbals[i].set_q(q[2 * i : 2 * i + 2])
    mujoco.mj_forward(twin.model, twin.data)
    frames = cams.capture(twin.data)
    p_feg = twin.world_to_feg(p_world)
    for i, frame in enumerate(frames):
        assert frame.image.shape == (240, 256, 3) and frame.image.dtype == np.uint8
        proj = project(p_feg, q[2 * i], q[2 * i + 1], i + 1, DEFAULT.camera)
        assert proj.valid and proj.in_view
        mask = orange(frame.image)
        rows, cols = np.nonzero(mask)
        assert mask.sum() > 50, "the ball should cover many pixels at this range"
        # the orange blob surrounds the pixel where the geometry says the ball projects;
        # its centroid sits near it (lit-from-above highlights wash out part of the
        # ball: the centroid shift of 3.4.3), and its size is the ball's angular size
        radius_col = DEFAULT.ball.radius / proj.depth * DEFAULT.camera.fx
        radius_row = DEFAULT.ball.radius / proj.depth * DEFAULT.camera.fy
        assert cols.min() < proj.pixel[0] < cols.max() and rows.min() < proj.pixel[1] < rows.max()
        assert abs(cols.mean() - proj.pixel[0]) < 0.15 * radius_col
        assert abs(rows.mean() - proj.pixel[1]) < 0.35 * radius_row
        assert cols.max() - cols.min() + 1 == pytest.approx(2 * radius_col, rel=0.2)


def test_eye_looking_away_sees_no_ball(twin_and_cameras):
    twin, cams = twin_and_cameras
    qa = twin.ix.ball_qpos
    twin.data.qpos[qa : qa + 3] = (0.5, 0.2, 0.9)
    q = aim(twin.world_to_feg(np.array([0.5, 0.8, 0.9]))).q  # 0.6 m to the side
    for i in range(2):
        twin.gimbals[i].set_q(q[2 * i : 2 * i + 2])
    mujoco.mj_forward(twin.model, twin.data)
    for frame in cams.capture(twin.data):
        assert orange(frame.image).sum() == 0


def test_video_has_the_overview_above_both_eyes_frame_by_frame(twin_and_cameras, tmp_path):
    import imageio.v2 as imageio

    twin, cams = twin_and_cameras
    path = tmp_path / "v.mp4"
    rec = VideoRecorder(twin.model, path, twin.ix.overview_camera, fps=10.0, width=320, height=240)
    red, blue = np.zeros((240, 256, 3), np.uint8), np.zeros((240, 256, 3), np.uint8)
    red[..., 0], blue[..., 2] = 255, 255
    rec.set_eye_images([red, blue])
    for _ in range(3):
        rec.write(twin.data)
    rec.close()
    frames = imageio.mimread(path)
    assert rec.frames_written == len(frames) == 3
    frame = frames[-1]
    assert frame.shape == (240 + 480, 320, 3)  # each eye 480 rows tall and half the width
    left, right = frame[600, 40].astype(int), frame[600, 280].astype(int)  # below the labels
    assert left[0] > 200 and left[2] < 60 and right[2] > 200 and right[0] < 60  # FEG 1 left, FEG 2 right
