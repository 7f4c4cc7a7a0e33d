"""The twin's vision link: both FEG cameras, their boards and the serial lines (2.3, 3.4.3, 5.3.2).

Block ``TwinVisionLink`` (implements ``activecatch.hw.interfaces.VisionLink``):

* ``capture(t)``: at 60 Hz (the cameras are externally synchronised, 2.1.2) both
  cameras take a field at time ``t``; each board turns it into packets (one per
  trained colour) through the chosen path, ``"rendered"`` (MuJoCo image ->
  ``VisionBoard``) or ``"fast"`` (``sim.fast_camera``: projection, lighting, keying
  and occlusion without rendering). Packets go into a ``DelayLine`` at their
  ``t_arrival`` (~0.035 s later, 3.4.3); fields the board overruns are missed (5.3.2).
* ``receive(t)``: the packets that have arrived by ``t``, oldest arrival first.
* ``attach(loop)``: adds ``capture`` to a ``MultiRateLoop`` at ``config.rates.camera_hz``.

Seeds: ``seed`` feeds ``numpy.random.SeedSequence(seed)``, spawned into the jitter
streams of board 1 and board 2 and the fast path's lighting stream, so both paths
draw the same board jitter for the same seed (same content -> same arrival times).

``train_ball_colour(twin)`` trains the colour histogram the boards key on (2.3): the
ball is shown to camera 1 up close under the scene's lights and the pixels of its
image (inside the anti-aliased rim) are the samples. Nothing is cached on disk.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from activecatch.geometry.stereo import aim
from activecatch.sim.fast_camera import DEFAULT_COLOURED_GEOMS, FastCameraParams, FastCameras, GeometricBoard
from activecatch.sim.runtime import DelayLine, MultiRateLoop
from activecatch.vision.board import BoardParams, VisionBoard
from activecatch.vision.colour import ColourHistogram, ColourTable
from activecatch.vision.packet import BlobPacket

PATHS = ("fast", "rendered")


def camera1_centre(room) -> np.ndarray:
    """Camera 1's centre of rotation in the world: the FEG origin + D along FEG x (3.2.2)."""
    return room.p_world_feg + room.R_world_feg @ np.array([room.half_baseline, 0.0, 0.0])


@dataclass(frozen=True)
class TrainingPose:
    """Where the ball is held to train the colour (choose; the thesis says only that
    the colour is shown to the cameras, 2.3).

    The ball is put ``distance`` m from camera 1 on the line toward ``p_look_world``
    (the middle of the tosses' flight, in front of the arm), and both eyes look at it.
    At 1 m the ball is ~48 x 59 px, so most of its visible side is sampled; the pixels
    within ``erode_px`` of its rim (blends with the background) are left out, and
    only those inside ``inner_fraction`` of the image's half-extents are taken.
    ``TrainingPose.at(room, p_world)`` holds the ball at a given world point.
    """

    p_look_world: tuple[float, float, float] = (1.2, 0.0, 1.1)
    distance: float = 1.5
    erode_px: int = 2
    inner_fraction: float = 0.7
    min_count: int = 1
    grow: int = 1

    @classmethod
    def at(cls, room, p_world, **kw) -> TrainingPose:
        """The pose that holds the ball at ``p_world`` (m, world frame)."""
        p = np.asarray(p_world, float)
        return cls(p_look_world=tuple(p.tolist()), distance=float(np.linalg.norm(p - camera1_centre(room))), **kw)

    def ball_position(self, twin) -> np.ndarray:
        c1 = camera1_centre(twin.config.room)
        u = np.asarray(self.p_look_world, float) - c1
        return c1 + self.distance * u / np.linalg.norm(u)


def volume_training_poses(room) -> tuple[TrainingPose, ...]:
    """Ball positions spread over the tosses' flight (the "improved" colour training; not in
    the thesis): the thrower's release region (1.5-2.5 m out, 0.85-1.15 m up, sim.thrower),
    the top of the flight and the catch region in front of the arm (0.35-0.75 m from its axis,
    -0.2-0.4 m about its base, 4.4.1), each at the middle and both sides of the +/-35 deg the
    throws come from. The whole visible disc is sampled (``inner_fraction`` 1), so the sides
    the lights make brighter or darker than the middle are in the table (3.4.3, 5.3.2). The
    one-pose training's pose comes first, so this table keys everything that one does."""
    base = room.p_world_wam
    poses = [TrainingPose()]
    for radius, height in ((2.0, 1.0), (1.3, 1.5), (0.6, 0.8)):
        for azimuth in np.radians((-30.0, 0.0, 30.0)):
            p = base + np.array([radius * math.cos(azimuth), radius * math.sin(azimuth), height - base[2]])
            poses.append(TrainingPose.at(room, p, inner_fraction=1.0))
    return tuple(poses)


def _training_data(twin, pose: TrainingPose) -> mujoco.MjData:
    """A copy of the twin's state with the ball held at the training point, eyes on it."""
    data = copy.copy(twin.data)
    p = pose.ball_position(twin)
    qa, va = twin.ix.ball_qpos, twin.ix.ball_qvel
    data.qpos[qa : qa + 3] = p
    data.qpos[qa + 3 : qa + 7] = (1.0, 0.0, 0.0, 0.0)
    data.qvel[va : va + 6] = 0.0
    q = aim(twin.world_to_feg(p), limits=None)
    if not q.valid:
        raise ValueError(f"the eyes cannot look at the training point: {q.reason}")
    feg = twin.config.feg
    # camera 1 is the one trained by default; camera 2 only has to stay within its range
    q_feg = np.clip(q.q, -np.array([feg.tilt_range, feg.pan_range] * 2), np.array([feg.tilt_range, feg.pan_range] * 2))
    for i in range(2):
        data.qpos[twin.ix.feg_qpos[i]] = q_feg[2 * i : 2 * i + 2]
    mujoco.mj_forward(twin.model, data)
    return data


def _training_mask(rr: np.ndarray, cc: np.ndarray, shape: tuple[int, int], pose: TrainingPose) -> np.ndarray:
    """The sampled pixels of the ball's image: inside ``inner_fraction`` of its half-extents,
    ``erode_px`` from its rim."""
    mask = np.zeros(shape, np.uint8)
    if len(rr):
        r_c, c_c = rr.mean(), cc.mean()
        a_r = 0.5 * (rr.max() - rr.min() + 1)
        a_c = 0.5 * (cc.max() - cc.min() + 1)
        inner = ((rr - r_c) / a_r) ** 2 + ((cc - c_c) / a_c) ** 2 <= pose.inner_fraction**2
        mask[rr[inner], cc[inner]] = 1
    if pose.erode_px > 0:
        mask = cv2.erode(mask, np.ones((3, 3), np.uint8), iterations=int(pose.erode_px))
    return mask.astype(bool)


def train_ball_colour(
    twin,
    *,
    rendered: bool = True,
    name: str = "orange",
    pose: TrainingPose | Sequence[TrainingPose] = TrainingPose(),
    cameras: Sequence[int] = (0,),
    fast_params: FastCameraParams = FastCameraParams(),
) -> ColourTable:
    """Train the boards' colour table on the ball, shown to the cameras (2.3).

    ``pose``: one pose (by default the ball up close to camera 1) or several, whose samples
    add up (training is cumulative, 2.3); ``cameras``: the cameras (0-based) whose views are
    sampled at each pose. The first pose's ``min_count`` and ``grow`` make the table.
    rendered=True renders the views (MuJoCo) and samples the images; False samples the
    colours the geometric path predicts for the same pixels (no rendering needed), so
    the fast path can run where no OpenGL is available. The twin is not changed.
    """
    poses = (pose,) if isinstance(pose, TrainingPose) else tuple(pose)
    if not poses:
        raise ValueError("train_ball_colour needs at least one pose")
    cameras = tuple(int(k) for k in cameras)
    if not cameras or any(k not in (0, 1) for k in cameras):
        raise ValueError(f"cameras must be a non-empty subset of (0, 1), got {cameras}")
    geo = FastCameras(twin.model, twin.ix.feg_cameras, None, fast_params)
    cm = geo.camera_model
    cams = None
    if rendered:
        from activecatch.sim.render import FegCameras

        cams = FegCameras(twin.model, twin.ix.feg_cameras, cm)
    samples = []
    try:
        for pz in poses:
            data = _training_data(twin, pz)
            images = cams.capture(data) if cams is not None else None
            for k in cameras:
                rr, cc, rgb = geo.object_pixels(data, k, twin.ix.ball_geom, visible_only=True)
                mask = _training_mask(rr, cc, (cm.height, cm.width), pz)
                if images is not None:
                    samples.append(images[k].image[mask])
                else:
                    full = np.zeros((cm.height, cm.width, 3), np.uint8)
                    full[rr, cc] = rgb
                    samples.append(full[mask])
    finally:
        if cams is not None:
            cams.close()
    samples = np.concatenate(samples)
    if not len(samples):
        raise ValueError("the ball is not visible to the trained cameras at the training points")
    hist = ColourHistogram.from_samples(name, samples, min_count=poses[0].min_count, grow=poses[0].grow)
    return ColourTable([hist])


class TwinVisionLink:
    """The two vision boards of the twin behind the ``VisionLink`` interface (2.3).

    twin: the ``sim.twin.Twin``; path: ``"fast"`` or ``"rendered"``; colour_table: the
    trained colours (default ``train_ball_colour(twin)``, rendered for the rendered path,
    predicted for the fast one); board_params: ``BoardParams`` of both boards;
    seed: see the module docstring; fast_params / coloured_geoms: the fast path's.
    """

    def __init__(
        self,
        twin,
        path: str = "fast",
        colour_table: ColourTable | None = None,
        board_params: BoardParams | None = None,
        seed: int = 0,
        fast_params: FastCameraParams | None = None,
        coloured_geoms: Sequence[str | int] = DEFAULT_COLOURED_GEOMS,
    ) -> None:
        if path not in PATHS:
            raise ValueError(f"path must be one of {PATHS}, got {path!r}")
        if board_params is not None and not isinstance(board_params, BoardParams):
            raise ValueError(f"board_params must be BoardParams, got {type(board_params).__name__}")
        self.twin = twin
        self.path = path
        self.board_params = board_params if board_params is not None else BoardParams()
        self.fast_params = fast_params if fast_params is not None else FastCameraParams()
        if colour_table is None:
            colour_table = train_ball_colour(twin, rendered=(path == "rendered"), fast_params=self.fast_params)
        self.colour_table = colour_table
        ss = np.random.SeedSequence(seed)
        board_ss = ss.spawn(3)
        self._rng_light = np.random.default_rng(board_ss[2])
        rngs = [np.random.default_rng(s) for s in board_ss[:2]]
        self._line: DelayLine[BlobPacket] = DelayLine()
        self._cameras = None
        self._fast = None
        if path == "rendered":
            from activecatch.sim.render import FegCameras

            self._cameras = FegCameras(twin.model, twin.ix.feg_cameras, twin.config.camera)
            self.boards = tuple(VisionBoard(k + 1, colour_table, self.board_params, rngs[k]) for k in range(2))
        else:
            self._fast = FastCameras(twin.model, twin.ix.feg_cameras, colour_table, self.fast_params,
                                     self.board_params, coloured_geoms, twin.config.camera)
            self.boards = tuple(GeometricBoard(k + 1, colour_table.names, self.board_params, rngs[k])
                                for k in range(2))
        self.fields = 0
        self.packets_sent = 0

    def capture(self, t: float) -> list[BlobPacket]:
        """Both cameras take a field at time ``t`` (s) from the twin's current state; the
        packets made are queued for their arrival and also returned (ground truth)."""
        t = float(t)
        # MuJoCo's positions (geom_xpos, cam_xpos) date from the start of the last
        # step; bring them to this instant so the image shows the state at t
        m, d = self.twin.model, self.twin.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        made: list[BlobPacket] = []
        if self._cameras is not None:
            frames = self._cameras.capture(self.twin.data)
            for board, frame in zip(self.boards, frames):
                out = board.process_all(frame.image, t)
                if out is not None:
                    made.extend(out.values())
        else:
            sd = self.fast_params.gain_jitter_sd
            for k, board in enumerate(self.boards):
                # one gain draw per camera field, whether or not the board takes it
                gain = 1.0 + float(self._rng_light.normal(0.0, sd)) if sd > 0 else 1.0
                frame = board.admit(t)
                if frame is None:
                    continue
                content = self._fast.analyse(self.twin.data, k, gain)
                made.extend(board.finish(frame, content, t).values())
        for packet in made:
            self._line.push(packet.t_arrival, packet)
        self.fields += 1
        self.packets_sent += len(made)
        return made

    def receive(self, t: float) -> list[BlobPacket]:
        """Packets arrived by ``t`` and not yet received, oldest arrival first."""
        return self._line.pop_ready(float(t))

    def attach(self, loop: MultiRateLoop) -> None:
        """Run ``capture`` in ``loop`` at the camera rate (60 Hz, 2.1.2)."""
        loop.add_block("vision", self.twin.config.rates.camera_hz, self.capture)

    def close(self) -> None:
        if self._cameras is not None:
            self._cameras.close()
            self._cameras = None

    def __enter__(self) -> TwinVisionLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
