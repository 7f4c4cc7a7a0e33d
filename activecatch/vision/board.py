"""The 68332 blob-detector vision board of one camera (2.3, 3.2.3, 3.4.3, 5.3.2).

Block: ``VisionBoard.process(image, t_capture) -> BlobPacket | None``.

* input: one 256 x 240 RGB field image (H x W x 3 uint8, rows x cols) and the time
  it was taken, at 60 Hz;
* keying: a ``ColourTable`` (<= 3 trained colours) turns the usable window of the
  image (~230 x 230, 2.3) into one binary image per colour;
* blobs: 8-connected components; for the largest ``max_blobs`` (<= 10): centre of
  area, pixel count, major-axis angle (eq. 3.26), aspect ratio (eqs. 3.27-3.28);
* timing: a packet arrives ``latency`` after capture, ~0.035 s on average (3.4.3),
  longer for bigger or more ragged binary images (5.3.2, 6.1); when the work on a
  field takes longer than a field period the board misses the next field and its
  output drops to 30 Hz (5.3.2).

Moments and sign convention (3.2.3). With x = col - col_c to the right and
y = -(row - row_c) *up* (image rows grow downward, so y flips their sign), the
second moments of the blob's area are I_x = sum y^2 (about the x axis),
I_y = sum x^2, I_xy = sum x y. Each pixel is a unit square, so 1/12 is added to
I_x and I_y per pixel: a w x h rectangle then gives exactly w^2/h^2 as the ratio of
its principal moments and a single pixel gives a finite aspect of 1. Eq. 3.26,
tan 2 theta = -2 I_xy / (I_x - I_y), gives the principal directions; eqs. 3.27-3.28
give the moments I_x', I_y' about the axes at theta and theta + pi/2. The major axis
is the one with the smaller moment about it; its angle is reported from +col toward
image up, in (-pi/2, pi/2], and aspect = sqrt(I_max / I_min) (``packet`` module).

Timing model (choose; the thesis gives the mean and the causes, not the parts):
``t_arrival = t_capture + readout_s + compute + serial``, where the field is scanned
in over ``readout_s`` (one NTSC field period), ``compute = compute_base_s +
compute_per_pixel_s * pixels + compute_per_edge_s * edges + compute_per_blob_s *
blobs + jitter`` (pixels and boundary edges of every keyed colour in the window,
blobs reported), and ``serial`` sends the packet's bytes at 38400 bps (2.3).
Overrun rule (5.3.2): the board starts on a field when its scan-in ends, if it is
idle; a field that is ready while the board is still computing on the previous one
is missed (``process`` returns None). So compute > 1/60 s drops the next field
(30 Hz out), compute > 2/60 s drops two (20 Hz).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import cv2
import numpy as np

from activecatch.config import DEFAULT
from activecatch.vision.colour import ColourTable, _check_image, _cv_compatible
from activecatch.vision.packet import MAX_BLOBS, Blob, BlobPacket

# Grey levels of the binary view (Fig. 2-5): colour 0 white, then lighter to darker grey.
_VIEW_LEVELS = (255, 170, 85)
_ANNOTATION_LEVEL = 128


@dataclass(frozen=True)
class BoardParams:
    """Parameters of one vision board, each with its source (2.3, 3.4.3, 5.3.2)."""

    # image the board digitises: one field, ~256 columns, half the CCD lines (2.3, config.CameraModel)
    image_height: int = DEFAULT.camera.height
    image_width: int = DEFAULT.camera.width
    # unused border: "excluding the unused border ... approximately 230x230" (2.3)
    border_rows: int = 5
    border_cols: int = 13
    # "full information for up to approximately ten blobs" (2.3)
    max_blobs: int = MAX_BLOBS
    # choose: smallest component reported as a blob (1 = every keyed pixel counts)
    min_blob_pixels: int = 1
    # camera field period, 60 Hz NTSC, cameras externally synchronised (2.1.2, config.Rates)
    frame_period: float = 1.0 / DEFAULT.rates.camera_hz
    # choose: a field is scanned in over one field period before the work on it ends (2.1.2)
    readout_s: float = 1.0 / DEFAULT.rates.camera_hz
    # choose: fixed work per field; with the terms below a ball blob of radius 20 px
    # (1257 px, 164 edges, 1 blob) gives a mean latency of 0.0347 s (~0.035 s, 3.4.3)
    compute_base_s: float = 0.012
    # "the latency time itself is variable, depending upon the number of edges and
    # 'white' pixels in the image" (6.1); "number of pixels, blobs, and edges" (5.3.2)
    compute_per_pixel_s: float = 1.2e-6
    compute_per_edge_s: float = 6.0e-6
    # "adding additional blobs increases the required computing" (2.3)
    compute_per_blob_s: float = 4.0e-4
    # choose: spread of the work time for the same content, normal, clipped at 3 sd
    jitter_sd_s: float = 5.0e-4
    # serial link to the VME I/O board: 38400 bps (2.3); 8N1 framing, 10 bits a byte (choose)
    serial_bps: float = 38400.0
    serial_bits_per_byte: int = 10
    # choose: packet layout, a header (frame count, colour, blob count) plus one record
    # per blob (row, col, pixel count, angle, aspect)
    header_bytes: int = 4
    bytes_per_blob: int = 8

    def __post_init__(self) -> None:
        ints = ("image_height", "image_width", "border_rows", "border_cols", "max_blobs",
                "min_blob_pixels", "serial_bits_per_byte", "header_bytes", "bytes_per_blob")
        for name in ints:
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 0:
                raise ValueError(f"BoardParams.{name} must be an integer >= 0, got {v!r}")
        if self.image_height < 1 or self.image_width < 1:
            raise ValueError("BoardParams image size must be at least 1 x 1")
        if 2 * self.border_rows >= self.image_height or 2 * self.border_cols >= self.image_width:
            raise ValueError("BoardParams borders leave no usable window")
        if not 1 <= self.max_blobs <= MAX_BLOBS:
            raise ValueError(f"BoardParams.max_blobs must be in [1, {MAX_BLOBS}], got {self.max_blobs}")
        if self.min_blob_pixels < 1:
            raise ValueError("BoardParams.min_blob_pixels must be >= 1")
        for name in ("frame_period", "serial_bps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"BoardParams.{name} must be finite and > 0, got {v!r}")
        for name in ("readout_s", "compute_base_s", "compute_per_pixel_s", "compute_per_edge_s",
                     "compute_per_blob_s", "jitter_sd_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"BoardParams.{name} must be finite and >= 0, got {v!r}")

    @property
    def window(self) -> tuple[slice, slice]:
        """Rows and columns of the usable window (2.3), in full-image pixel indices."""
        return (
            slice(self.border_rows, self.image_height - self.border_rows),
            slice(self.border_cols, self.image_width - self.border_cols),
        )


def compute_time(params: BoardParams, pixels: int, edges: int, blobs: int) -> float:
    """Work time of the board on one field without jitter, s (5.3.2, 6.1).

    pixels, edges: keyed pixels and their boundary length (pixel sides), all colours.
    blobs: blobs reported.
    """
    return (
        params.compute_base_s
        + params.compute_per_pixel_s * pixels
        + params.compute_per_edge_s * edges
        + params.compute_per_blob_s * blobs
    )


def serial_time(params: BoardParams, blobs: int) -> float:
    """Time to send a packet of ``blobs`` blobs over the 38400 bps line, s (2.3)."""
    n_bytes = params.header_bytes + params.bytes_per_blob * blobs
    return n_bytes * params.serial_bits_per_byte / params.serial_bps


class BoardClock:
    """Field bookkeeping and the overrun rule of one board (5.3.2).

    Usage per camera field: ``frame = clock.admit(t_capture)``; if it is not None,
    do the work and call ``clock.finish(compute_s, blobs)`` for ``t_arrival``.
    Shared with the geometric vision path so both drop the same fields.
    """

    def __init__(self, params: BoardParams) -> None:
        self.params = params
        self._frames = 0
        self._last_t: float | None = None
        self._busy_until = -math.inf
        self._serial_free = -math.inf
        self._pending: float | None = None

    @property
    def frame_count(self) -> int:
        """Camera fields given to the board so far (dropped ones included)."""
        return self._frames

    def admit(self, t_capture: float) -> int | None:
        """Register a field taken at ``t_capture``; its frame count, or None if missed."""
        t = float(t_capture)
        if not math.isfinite(t):
            raise ValueError(f"t_capture must be finite, got {t_capture!r}")
        if self._last_t is not None and t <= self._last_t:
            raise ValueError(f"t_capture {t!r} does not follow the previous field's {self._last_t!r}")
        if self._pending is not None:
            raise ValueError("BoardClock.admit called again before finish")
        self._last_t = t
        frame = self._frames
        self._frames += 1
        t_ready = t + self.params.readout_s
        if t_ready < self._busy_until:
            return None  # still computing on an earlier field: this one is missed
        self._pending = t_ready
        return frame

    def finish(self, compute_s: float, blobs: int) -> float:
        """Close the admitted field: the board is busy for ``compute_s``; returns t_arrival."""
        if self._pending is None:
            raise ValueError("BoardClock.finish called without an admitted field")
        if not (math.isfinite(compute_s) and compute_s >= 0):
            raise ValueError(f"compute_s must be finite and >= 0, got {compute_s!r}")
        t_done = self._pending + compute_s
        self._pending = None
        self._busy_until = t_done
        # the serial line sends one packet at a time
        t_send = max(t_done, self._serial_free)
        self._serial_free = t_send + serial_time(self.params, blobs)
        return self._serial_free


def blob_from_moments(
    m00: float,
    m10: float,
    m01: float,
    mu20: float,
    mu11: float,
    mu02: float,
    row0: float = 0.0,
    col0: float = 0.0,
) -> Blob:
    """A ``Blob`` from the raw and central moments of a binary region (3.2.3).

    Moments in OpenCV's naming, x = column, y = row (downward), over pixels of value
    1: m00 area, m10 = sum x, m01 = sum y, mu20 = sum dx^2, mu11 = sum dx dy,
    mu02 = sum dy^2. (row0, col0) is the region's offset in the image.
    Angle from eq. 3.26, principal moments from eqs. 3.27-3.28 (module docstring).
    """
    if not m00 >= 1:
        raise ValueError(f"a blob needs at least one pixel, got area {m00!r}")
    col = col0 + m10 / m00
    row = row0 + m01 / m00
    # y up: I_x = sum y^2, I_y = sum x^2, I_xy = sum x y = -mu11; +1/12 per unit-square pixel
    i_x = mu02 + m00 / 12.0
    i_y = mu20 + m00 / 12.0
    i_xy = -mu11
    two_theta = math.atan2(-2.0 * i_xy, i_x - i_y)  # eq. 3.26
    c2, s2 = math.cos(two_theta), math.sin(two_theta)
    i_x_p = 0.5 * (i_x + i_y) + 0.5 * (i_x - i_y) * c2 - i_xy * s2  # eq. 3.27
    i_y_p = 0.5 * (i_x + i_y) - 0.5 * (i_x - i_y) * c2 + i_xy * s2  # eq. 3.28
    theta = 0.5 * two_theta
    i_max, i_min = max(i_x_p, i_y_p), min(i_x_p, i_y_p)
    if i_max - i_min <= 1e-12 * (i_max + i_min):
        angle, aspect = 0.0, 1.0  # no principal direction (a disc): report horizontal
    else:
        # the major axis has the smaller moment about it
        angle = theta if i_x_p < i_y_p else theta + 0.5 * math.pi
        angle = math.remainder(angle, math.pi)
        if angle <= -0.5 * math.pi:
            angle += math.pi
        aspect = math.sqrt(i_max / i_min)
    return Blob(row=row, col=col, pixels=int(round(m00)), angle=angle, aspect=aspect)


def _as_mask(mask: np.ndarray) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.size == 0:
        raise ValueError(f"mask must be a non-empty 2-D array, got shape {mask.shape}")
    if mask.dtype == bool:
        mask = mask.view(np.uint8)
    elif mask.dtype != np.uint8:
        mask = (mask != 0).view(np.uint8)
    if mask.strides[1] != 1 or mask.strides[0] < mask.shape[1]:
        mask = np.ascontiguousarray(mask)
    return mask


def boundary_length(mask: np.ndarray) -> int:
    """Pixel sides between set and unset pixels (outside the mask counts as unset).

    The board's "edges" (5.3.2): a w x h rectangle has 2 (w + h).
    """
    m = _as_mask(mask)
    return _boundary_length(m)


def _boundary_length(m: np.ndarray) -> int:
    p = cv2.copyMakeBorder(m, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0) != 0
    return int(np.count_nonzero(p[:, 1:] != p[:, :-1]) + np.count_nonzero(p[1:, :] != p[:-1, :]))


def _analyse_mask(
    m: np.ndarray, max_blobs: int, min_pixels: int, row0: int, col0: int
) -> tuple[tuple[Blob, ...], int, int]:
    """Blobs, keyed pixels and boundary length of a uint8 mask (nonzero = set)."""
    x, y, w, h = cv2.boundingRect(m)
    if w == 0 or h == 0:
        return (), 0, 0
    # connected components only on the bounding region of the mask (speed)
    roi = m[y : y + h, x : x + w]
    pixels = cv2.countNonZero(roi)
    edges = _boundary_length(roi)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(roi, connectivity=8, ltype=cv2.CV_32S)
    areas = stats[1:, cv2.CC_STAT_AREA]
    order = np.argsort(-areas, kind="stable")
    order = order[areas[order] >= min_pixels][:max_blobs]
    blobs = []
    for k in order:
        label = int(k) + 1
        bx, by, bw, bh = (int(v) for v in stats[label, :4])
        region = (labels[by : by + bh, bx : bx + bw] == label).view(np.uint8)
        mo = cv2.moments(region, binaryImage=True)
        blobs.append(
            blob_from_moments(
                mo["m00"], mo["m10"], mo["m01"], mo["mu20"], mo["mu11"], mo["mu02"],
                row0=row0 + y + by, col0=col0 + x + bx,
            )
        )
    return tuple(blobs), pixels, edges


def analyse_mask(
    mask: np.ndarray,
    max_blobs: int = MAX_BLOBS,
    min_pixels: int = 1,
    origin: tuple[int, int] = (0, 0),
) -> tuple[tuple[Blob, ...], int, int]:
    """One colour's binary image as the board analyses it (2.3, 5.3.2), in one pass:
    its blobs (``find_blobs``), its set pixels and its boundary length (``boundary_length``)."""
    if int(max_blobs) != max_blobs or not 1 <= max_blobs <= MAX_BLOBS:
        raise ValueError(f"max_blobs must be in [1, {MAX_BLOBS}], got {max_blobs!r}")
    return _analyse_mask(_as_mask(mask), int(max_blobs), int(min_pixels), *origin)


def find_blobs(
    mask: np.ndarray,
    max_blobs: int = MAX_BLOBS,
    min_pixels: int = 1,
    origin: tuple[int, int] = (0, 0),
) -> tuple[Blob, ...]:
    """8-connected blobs of a binary image, largest first, at most ``max_blobs`` (2.3).

    mask: 2-D, nonzero = set. origin: (row, col) of mask[0, 0] in the image.
    Ties in size keep raster order of the blobs' first pixels.
    """
    return analyse_mask(mask, max_blobs, min_pixels, origin)[0]


@dataclass(frozen=True)
class FrameContent:
    """What the board found in one field: blobs per colour and the work they cost."""

    blobs: Mapping[str, tuple[Blob, ...]]
    pixels: int  # keyed pixels in the window, all colours
    edges: int  # their boundary length, pixel sides

    @property
    def n_blobs(self) -> int:
        return sum(len(b) for b in self.blobs.values())


class VisionBoard:
    """One camera's blob-detector board (2.3).

    Ports: in ``image`` (H x W x 3 uint8 RGB) with ``t_capture`` (s) at 60 Hz; out one
    ``BlobPacket`` per trained colour (``process_all``) or for the first colour of the
    table (``process``, the thesis used one colour, 2.3), or None when the field is
    missed by an overrun (5.3.2). Stateful: frame count, busy time, the jitter ``rng``.
    """

    def __init__(
        self, camera: int, table: ColourTable, params: BoardParams, rng: np.random.Generator
    ) -> None:
        if isinstance(camera, bool) or camera not in (1, 2):
            raise ValueError(f"camera must be 1 or 2, got {camera!r}")
        if not isinstance(table, ColourTable) or len(table) == 0:
            raise ValueError("the board needs a ColourTable with at least one trained colour")
        if not isinstance(params, BoardParams):
            raise ValueError(f"params must be BoardParams, got {type(params).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.camera = int(camera)
        self.table = table
        self.params = params
        self.rng = rng
        self.clock = BoardClock(params)
        self._rows, self._cols = params.window
        levels = np.zeros(256, np.uint8)
        for code in range(1, 8):
            levels[code] = _VIEW_LEVELS[(code & -code).bit_length() - 1]
        self._view_lut = levels

    @property
    def frame_count(self) -> int:
        """Camera fields given to the board so far."""
        return self.clock.frame_count

    def _check(self, image: object) -> np.ndarray:
        image = _check_image(image)
        expected = (self.params.image_height, self.params.image_width, 3)
        if image.shape != expected:
            raise ValueError(f"image must have shape {expected} (rows, cols, RGB), got {image.shape}")
        return _cv_compatible(image)

    def _codes(self, image: np.ndarray) -> np.ndarray:
        return self.table.codes(image[self._rows, self._cols])

    def analyse(self, image: np.ndarray) -> FrameContent:
        """Key and measure one image without touching the board's state (2.3, 3.2.3)."""
        image = self._check(image)
        codes = self._codes(image)
        row0, col0 = self._rows.start, self._cols.start
        single = len(self.table) == 1
        blobs: dict[str, tuple[Blob, ...]] = {}
        pixels = edges = 0
        for k, name in enumerate(self.table.names):
            mask = codes if single else np.bitwise_and(codes, np.uint8(1 << k))
            b, p, e = _analyse_mask(mask, self.params.max_blobs, self.params.min_blob_pixels, row0, col0)
            blobs[name] = b
            pixels += p
            edges += e
        return FrameContent(blobs=blobs, pixels=pixels, edges=edges)

    def process_all(self, image: np.ndarray, t_capture: float) -> dict[str, BlobPacket] | None:
        """One packet per trained colour for the field taken at ``t_capture``, or None if missed."""
        image = self._check(image)
        frame = self.clock.admit(t_capture)
        if frame is None:
            return None
        t = float(t_capture)
        content = self.analyse(image)
        p = self.params
        jitter = 0.0
        if p.jitter_sd_s > 0:
            cap = 3.0 * p.jitter_sd_s
            jitter = float(np.clip(self.rng.normal(0.0, p.jitter_sd_s), -cap, cap))
        work = max(0.0, compute_time(p, content.pixels, content.edges, content.n_blobs) + jitter)
        t_arrival = self.clock.finish(work, content.n_blobs)
        return {
            name: BlobPacket(self.camera, name, frame, t, t_arrival, blobs)
            for name, blobs in content.blobs.items()
        }

    def process(self, image: np.ndarray, t_capture: float) -> BlobPacket | None:
        """The packet of the table's first colour, or None if the field is missed (5.3.2)."""
        packets = self.process_all(image, t_capture)
        return None if packets is None else packets[self.table.names[0]]

    def binary_view(self, image: np.ndarray) -> np.ndarray:
        """The board's monitor output (Fig. 2-5): H x W uint8, keyed pixels of colour 0
        white (255), colours 1 and 2 grey (170, 85), everything else and the unused
        border black."""
        image = self._check(image)
        view = np.zeros(image.shape[:2], np.uint8)
        view[self._rows, self._cols] = cv2.LUT(self._codes(image), self._view_lut)
        return view

    def save_binary_view(
        self, image: np.ndarray, path: str | PathLike[str], annotate: bool = True
    ) -> Path:
        """Write the binary view to an image file (PNG etc.), as in Fig. 2-5.

        annotate: also draw the usable window, each blob's centre cross and its
        major axis (half length that of the equal-area ellipse of the blob's aspect).
        """
        view = self.binary_view(image)
        if annotate:
            r, c = self._rows, self._cols
            cv2.rectangle(view, (c.start - 1, r.start - 1), (c.stop, r.stop), _ANNOTATION_LEVEL, 1)
            for blobs in self.analyse(image).blobs.values():
                for b in blobs:
                    half = math.sqrt(b.pixels * b.aspect / math.pi)
                    dc, dr = half * math.cos(b.angle), -half * math.sin(b.angle)  # up is -row
                    p0 = (int(round(b.col - dc)), int(round(b.row - dr)))
                    p1 = (int(round(b.col + dc)), int(round(b.row + dr)))
                    cv2.line(view, p0, p1, _ANNOTATION_LEVEL, 1)
                    centre = (int(round(b.col)), int(round(b.row)))
                    cv2.drawMarker(view, centre, _ANNOTATION_LEVEL, cv2.MARKER_CROSS, 7, 1)
        path = Path(path)
        try:
            ok = cv2.imwrite(str(path), view)
        except cv2.error as exc:
            raise ValueError(f"cannot write binary view to {path}: {exc.msg.strip()}") from None
        if not ok:
            raise ValueError(f"cannot write binary view to {path}")
        return path
