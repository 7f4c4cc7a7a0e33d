"""The vision packet: what one blob-detector board sends per camera field (2.3, Fig. 2-5).

One format for both vision paths: the rendered path (``vision.board.VisionBoard``,
which segments a twin image) and the fast geometric path (which projects the ball
straight into the image). Consumers (servoing 3.4.2, tracking 3.4.3, triangulation
3.2.2, grasping 3.5) see only this.

Image coordinates (the board's, in pixels of the 256 x 240 field image):

* ``row`` grows downward, ``col`` grows to the right; the centre of pixel
  ``image[r, c]`` is at ``(row, col) = (r, c)``.
* ``angle`` of the major axis is measured from the image +column axis toward image
  *up* (decreasing row), i.e. counter-clockwise on the screen, in (-pi/2, pi/2].
  A blob elongated up-and-to-the-right has a positive angle.
* ``aspect`` = sqrt(I_max / I_min) >= 1: the square root of the ratio of the larger
  to the smaller principal second moment of the blob's area (2.3 footnote 3,
  eqs. 3.27-3.28). A disc gives 1; a rod of length L and width W gives ~L/W.
  Moments are taken in pixel units: pixels are not square (fy = 1.25 fx in
  ``config.CameraModel``), so a sphere images as a blob of aspect ~1.25 with its
  major axis vertical.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_BLOBS = 10
"""The boards report full information for up to about ten blobs per frame (2.3)."""


@dataclass(frozen=True)
class Blob:
    """One connected blob of a trained colour (2.3, 3.2.3).

    row, col: centre of area (first moments), pixels, floats.
    pixels: pixel count (area), >= 1.
    angle: major-axis angle, rad, from +col toward image up, in (-pi/2, pi/2] (eq. 3.26).
    aspect: sqrt(I_max / I_min) >= 1 (eqs. 3.27-3.28).
    """

    row: float
    col: float
    pixels: int
    angle: float
    aspect: float

    def __post_init__(self) -> None:
        for name in ("row", "col", "angle", "aspect"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Blob.{name} must be finite, got {getattr(self, name)!r}")
        if int(self.pixels) != self.pixels or self.pixels < 1:
            raise ValueError(f"Blob.pixels must be an integer >= 1, got {self.pixels!r}")
        if not (-math.pi / 2 < self.angle <= math.pi / 2):
            raise ValueError(f"Blob.angle must lie in (-pi/2, pi/2], got {self.angle!r}")
        if self.aspect < 1.0:
            raise ValueError(f"Blob.aspect must be >= 1, got {self.aspect!r}")
        object.__setattr__(self, "pixels", int(self.pixels))


@dataclass(frozen=True)
class BlobPacket:
    """What one board reports for one colour of one camera field (2.3).

    camera: 1 or 2 (camera 1 at x = +D in the FEG frame).
    colour: name of the trained colour histogram.
    frame_count: index of the camera field this packet describes, counted over every
        field the board was given (dropped ones included, so a gap of 2 means one
        overrun, 5.3.2).
    t_capture: time the image was taken, s (the FEG joint angles to use are those
        at this time, 3.4.3).
    t_arrival: time the packet reaches the VME side, s (t_capture + latency).
    blobs: largest first, at most ``MAX_BLOBS``; ``()`` when nothing is seen.
    """

    camera: int
    colour: str
    frame_count: int
    t_capture: float
    t_arrival: float
    blobs: tuple[Blob, ...] = ()

    def __post_init__(self) -> None:
        blobs = tuple(self.blobs)
        object.__setattr__(self, "blobs", blobs)
        if self.camera not in (1, 2):
            raise ValueError(f"BlobPacket.camera must be 1 or 2, got {self.camera!r}")
        if not math.isfinite(self.t_capture) or not math.isfinite(self.t_arrival):
            raise ValueError("BlobPacket time stamps must be finite")
        if self.t_arrival < self.t_capture:
            raise ValueError(
                f"BlobPacket.t_arrival {self.t_arrival!r} precedes t_capture {self.t_capture!r}"
            )
        if int(self.frame_count) != self.frame_count or self.frame_count < 0:
            raise ValueError(f"BlobPacket.frame_count must be an integer >= 0, got {self.frame_count!r}")
        if len(blobs) > MAX_BLOBS:
            raise ValueError(f"BlobPacket holds at most {MAX_BLOBS} blobs, got {len(blobs)}")
        if not all(isinstance(b, Blob) for b in blobs):
            raise ValueError("BlobPacket.blobs must be Blob instances")
        if any(a.pixels < b.pixels for a, b in zip(blobs, blobs[1:])):
            raise ValueError("BlobPacket.blobs must be sorted largest first")

    @property
    def largest(self) -> Blob | None:
        """The largest blob, the one the thesis's stack uses (2.3), or None."""
        return self.blobs[0] if self.blobs else None

    @property
    def latency(self) -> float:
        """t_arrival - t_capture, s (~0.035 s on average, 3.4.3)."""
        return self.t_arrival - self.t_capture
