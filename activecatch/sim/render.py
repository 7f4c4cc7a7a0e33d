"""Rendering the twin's cameras: the FEG images and the overview video.

MuJoCo renders headless through EGL (``MUJOCO_GL=egl``, set by the package
unless the user chose another backend; ``MUJOCO_GL=osmesa`` is the software
fallback). On a CPU-only machine one 256 x 240 FEG frame costs tens of
milliseconds, which is why campaigns use the fast geometric camera path.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from activecatch.config import DEFAULT, CameraModel


class RenderError(RuntimeError):
    """MuJoCo's headless OpenGL cannot start here: no EGL or OSMesa library, or none that works."""


def _renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """``mujoco.Renderer``, with a failure of the OpenGL back end as a ``RenderError`` that says what to do."""
    # a back end that cannot start (glfw with no display) warns before it fails: the error says it all
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        try:
            renderer = mujoco.Renderer(model, height, width)
        except (ImportError, OSError, RuntimeError, mujoco.FatalError) as err:
            why = (str(err).strip().splitlines() or [type(err).__name__])[0]
            raise RenderError(f"cannot render headless with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} ({why}); "
                              "./activecatch.sh's set-up installs the EGL and OSMesa libraries, MUJOCO_GL=osmesa is "
                              "the software fallback, and --no-video runs without rendering") from err
    for w in said:  # a renderer that started: its warnings, if any, as they were
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return renderer


@dataclass(frozen=True)
class Frame:
    """One camera image (H x W x 3, uint8 RGB) and the time it was taken."""

    camera: int  # 1 or 2 for the FEG cameras, 0 for the overview
    t: float
    image: np.ndarray


class FegCameras:
    """The two synchronised FEG cameras (2.1.2: externally triggered together)."""

    def __init__(self, model: mujoco.MjModel, camera_ids, camera_model: CameraModel = DEFAULT.camera):
        self._model = model
        self._ids = tuple(int(i) for i in camera_ids)
        self._renderer = _renderer(model, camera_model.height, camera_model.width)

    def capture(self, data: mujoco.MjData) -> tuple[Frame, Frame]:
        frames = []
        for k, cam in enumerate(self._ids):
            self._renderer.update_scene(data, camera=cam)
            frames.append(Frame(k + 1, float(data.time), self._renderer.render().copy()))
        return frames[0], frames[1]

    def close(self) -> None:
        self._renderer.close()


def _label(img: np.ndarray, text: str) -> np.ndarray:
    import cv2

    out = np.ascontiguousarray(img)
    cv2.putText(out, text, (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
    return out


class VideoRecorder:
    """Overview camera on top, both eyes below, written as MP4.

    The eye images are shown at their true aspect: the board's pixels are 1.25
    times taller than wide (config.CameraModel), so 256 x 240 becomes 640 x 480.
    """

    def __init__(self, model: mujoco.MjModel, path: str | Path, overview_camera: int, fps: float = 30.0,
                 width: int = 1280, height: int = 720):
        import imageio.v2 as imageio

        self.fps = fps
        self._model = model
        self._overview = _renderer(model, height, width)
        self._cam = overview_camera
        self._width, self._height = width, height
        self._writer = imageio.get_writer(str(path), fps=fps, codec="libx264", quality=7, macro_block_size=16)
        self._eyes = [np.zeros((240, 256, 3), np.uint8), np.zeros((240, 256, 3), np.uint8)]
        self.frames_written = 0

    def set_eye_images(self, images) -> None:
        self._eyes = [np.asarray(im) for im in images]

    def write(self, data: mujoco.MjData, caption: str = "") -> None:
        import cv2

        self._overview.update_scene(data, camera=self._cam)
        top = _label(self._overview.render().copy(), caption or f"t = {data.time:5.2f} s")
        eye_w = self._width // 2
        eyes = [cv2.resize(e, (eye_w, 480), interpolation=cv2.INTER_NEAREST) for e in self._eyes]
        eyes = [_label(e, f"FEG {i + 1}") for i, e in enumerate(eyes)]
        strip = np.concatenate(eyes, axis=1)
        self._writer.append_data(np.concatenate([top, strip], axis=0))
        self.frames_written += 1

    def close(self) -> None:
        self._writer.close()
        self._overview.close()
