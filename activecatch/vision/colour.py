"""Colour training and colour keying as the blob-detector boards did it (2.3).

Training: the colour of interest is shown to the camera and a histogram over RGB
space is built from its pixels (2.3). RGB space is cut into ``2**bits`` bins per
channel (default 5 bits: 32 x 32 x 32 bins, the bin of a pixel being
``(r >> 3, g >> 3, b >> 3)``). A bin is "in" the colour when its count reaches
``min_count``; the set of "in" bins may then be grown by ``grow`` bins in every
direction (a 3 x 3 x 3 dilation per step) so that lighting changes the samples
missed are still keyed.

Keying: up to three trained histograms at once (2.3) live in a ``ColourTable``. Their
"in" sets are merged into one look-up table whose entry holds bit k for colour k, so
one table look-up per pixel gives every colour's binary image. The flat index of a
pixel is ``(r >> s) << 2b | (g >> s) << b | (b >> s)`` with ``s = 8 - bits``
(``lut_index``); the fast path does the same look-up with OpenCV's histogram
back-projection. The boards kept trained tables in EEPROM (2.3); here they go to
``.npz`` files (``ColourTable.save`` / ``ColourTable.load``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from os import PathLike

import cv2
import numpy as np
from scipy import ndimage

MAX_COLOURS = 3
"""Histograms a board can key at once (2.3)."""

DEFAULT_BITS = 5
"""Bits per channel of the histogram: 32 bins per channel (choose; 2.3 gives no figure)."""

_FORMAT_VERSION = 1


def _check_bits(bits: int) -> int:
    if int(bits) != bits or not 2 <= bits <= 6:
        raise ValueError(f"bits per channel must be an integer in [2, 6], got {bits!r}")
    return int(bits)


def _check_image(image: object, what: str = "image") -> np.ndarray:
    """An H x W x 3 uint8 RGB image, non-empty (any memory layout)."""
    if not isinstance(image, np.ndarray):
        raise ValueError(f"{what} must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ValueError(f"{what} must be uint8, got dtype {image.dtype}")
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"{what} must be H x W x 3 (RGB), got shape {image.shape}")
    if image.size == 0:
        raise ValueError(f"{what} is empty (shape {image.shape})")
    return image


def _cv_compatible(image: np.ndarray) -> np.ndarray:
    """A view OpenCV reads without surprises: packed pixels, positive row stride."""
    if image.strides[2] == 1 and image.strides[1] == 3 and image.strides[0] >= 3 * image.shape[1]:
        return image
    return np.ascontiguousarray(image)


def lut_index(rgb: np.ndarray, bits: int = DEFAULT_BITS) -> np.ndarray:
    """Flat histogram bin of each pixel: (r >> s) << 2b | (g >> s) << b | (b >> s), s = 8 - b.

    rgb: ... x 3 uint8 array. Returns an int64 array of the leading shape.
    """
    bits = _check_bits(bits)
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim < 1 or rgb.shape[-1] != 3:
        raise ValueError(f"rgb must be a ... x 3 uint8 array, got {rgb.dtype} {rgb.shape}")
    s = 8 - bits
    q = rgb.astype(np.int64) >> s
    return (q[..., 0] << (2 * bits)) | (q[..., 1] << bits) | q[..., 2]


@dataclass(frozen=True, eq=False)
class ColourHistogram:
    """A trained colour (2.3): the sample counts per RGB bin and the bins keyed "in".

    name: what the colour is called ("orange").
    counts: (n, n, n) int64 training counts, n = 2**bits, indexed [r_bin, g_bin, b_bin].
    min_count: a bin is in when its count is >= min_count (>= 1).
    grow: how many bins the in-set is dilated by (>= 0).
    Build one with ``from_samples`` or ``from_image``; ``in_bins`` is derived.
    """

    name: str
    counts: np.ndarray = field(repr=False)
    min_count: int = 1
    grow: int = 1
    in_bins: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"colour name must be a non-empty string, got {self.name!r}")
        counts = np.array(self.counts, dtype=np.int64, copy=True)
        n = counts.shape[0] if counts.ndim == 3 else 0
        if counts.ndim != 3 or counts.shape != (n, n, n) or n not in (4, 8, 16, 32, 64):
            raise ValueError(f"counts must be an (n, n, n) array with n = 2**bits, got {counts.shape}")
        if (counts < 0).any():
            raise ValueError("histogram counts must be >= 0")
        if int(self.min_count) != self.min_count or self.min_count < 1:
            raise ValueError(f"min_count must be an integer >= 1, got {self.min_count!r}")
        if int(self.grow) != self.grow or self.grow < 0:
            raise ValueError(f"grow must be an integer >= 0, got {self.grow!r}")
        in_bins = counts >= self.min_count
        if self.grow > 0 and in_bins.any():
            # scipy treats iterations=0 as "until stable", hence the guard
            in_bins = ndimage.binary_dilation(
                in_bins, structure=np.ones((3, 3, 3), bool), iterations=int(self.grow)
            )
        counts.setflags(write=False)
        in_bins.setflags(write=False)
        object.__setattr__(self, "counts", counts)
        object.__setattr__(self, "min_count", int(self.min_count))
        object.__setattr__(self, "grow", int(self.grow))
        object.__setattr__(self, "in_bins", in_bins)

    @property
    def bits(self) -> int:
        return int(self.counts.shape[0]).bit_length() - 1

    @classmethod
    def from_samples(
        cls,
        name: str,
        rgb: np.ndarray,
        *,
        bits: int = DEFAULT_BITS,
        min_count: int = 1,
        grow: int = 1,
    ) -> ColourHistogram:
        """Train from an N x 3 uint8 array of RGB samples of the colour (2.3)."""
        bits = _check_bits(bits)
        rgb = np.asarray(rgb)
        if rgb.dtype != np.uint8 or rgb.ndim != 2 or rgb.shape[1] != 3:
            raise ValueError(f"samples must be an N x 3 uint8 array, got {rgb.dtype} {rgb.shape}")
        if rgb.shape[0] == 0:
            raise ValueError("no samples to train the colour on")
        n = 1 << bits
        counts = np.bincount(lut_index(rgb, bits), minlength=n**3).reshape(n, n, n)
        return cls(name, counts, min_count=min_count, grow=grow)

    @classmethod
    def from_image(
        cls,
        name: str,
        image: np.ndarray,
        mask: np.ndarray,
        *,
        bits: int = DEFAULT_BITS,
        min_count: int = 1,
        grow: int = 1,
    ) -> ColourHistogram:
        """Train from the pixels of ``image`` (H x W x 3 uint8) where ``mask`` (H x W) is set."""
        image = _check_image(image)
        mask = np.asarray(mask)
        if mask.shape != image.shape[:2]:
            raise ValueError(f"mask shape {mask.shape} does not match image {image.shape[:2]}")
        return cls.from_samples(
            name, image[mask.astype(bool)], bits=bits, min_count=min_count, grow=grow
        )

    def add_samples(self, rgb: np.ndarray) -> ColourHistogram:
        """A new histogram with more training samples added (training is cumulative)."""
        more = ColourHistogram.from_samples(self.name, rgb, bits=self.bits, grow=0)
        return ColourHistogram(
            self.name, self.counts + more.counts, min_count=self.min_count, grow=self.grow
        )

    def contains(self, rgb: np.ndarray) -> np.ndarray:
        """Boolean of the leading shape of ``rgb`` (... x 3 uint8): is each colour in?"""
        return self.in_bins.reshape(-1)[lut_index(rgb, self.bits)]


class ColourTable:
    """Up to three trained colours keyed at once (2.3), in a fixed order.

    Bit k of the merged look-up table is colour k (``names[k]``).
    """

    def __init__(self, histograms: Iterable[ColourHistogram]) -> None:
        hists = tuple(histograms)
        if len(hists) > MAX_COLOURS:
            raise ValueError(f"a board keys at most {MAX_COLOURS} colours, got {len(hists)}")
        if not all(isinstance(h, ColourHistogram) for h in hists):
            raise ValueError("ColourTable takes ColourHistogram instances")
        names = tuple(h.name for h in hists)
        if len(set(names)) != len(names):
            raise ValueError(f"colour names must be unique, got {names}")
        if len({h.bits for h in hists}) > 1:
            raise ValueError("all colours of a table must use the same number of bits")
        self._hists = hists
        self._names = names
        self._bits = hists[0].bits if hists else DEFAULT_BITS
        n = 1 << self._bits
        codes = np.zeros((n, n, n), np.uint8)
        for k, h in enumerate(hists):
            codes |= h.in_bins.astype(np.uint8) << k
        codes.setflags(write=False)
        self._codes = codes
        # OpenCV would read a 3-D array as a 2-D many-channel one; wrap it as a true 3-D Mat
        self._codes_cv = cv2.Mat(codes.astype(np.float32), wrap_channels=False)
        self._ranges = [0, 256] * 3

    # --- structure -----------------------------------------------------------------

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def bits(self) -> int:
        return self._bits

    @property
    def histograms(self) -> tuple[ColourHistogram, ...]:
        return self._hists

    @property
    def code_lut(self) -> np.ndarray:
        """(n, n, n) uint8 look-up table, bit k set where colour k is in (read-only)."""
        return self._codes

    def __len__(self) -> int:
        return len(self._hists)

    def __getitem__(self, name: str) -> ColourHistogram:
        try:
            return self._hists[self._names.index(name)]
        except ValueError:
            raise KeyError(f"no colour named {name!r}; trained: {self._names}") from None

    def bit(self, name: str) -> int:
        """The code bit (1, 2 or 4) of a colour."""
        self[name]
        return 1 << self._names.index(name)

    def with_colour(self, histogram: ColourHistogram) -> ColourTable:
        """A new table with ``histogram`` added, or replacing the colour of the same name."""
        kept = [h for h in self._hists if h.name != histogram.name]
        if len(kept) == len(self._hists):
            return ColourTable([*self._hists, histogram])
        return ColourTable([histogram if h.name == histogram.name else h for h in self._hists])

    # --- keying --------------------------------------------------------------------

    def codes(self, image: np.ndarray) -> np.ndarray:
        """H x W uint8 with bit k set where the pixel is colour k: one look-up per pixel."""
        image = _cv_compatible(_check_image(image))
        out = cv2.calcBackProject([image], [0, 1, 2], self._codes_cv, self._ranges, 1.0)
        return out

    def classify(self, image: np.ndarray) -> dict[str, np.ndarray]:
        """A boolean H x W binary image per trained colour (2.3, Fig. 2-5)."""
        code = self.codes(image)
        return {name: (code & (1 << k)) != 0 for k, name in enumerate(self._names)}

    # --- storage (the boards' EEPROM, 2.3) -------------------------------------------

    def save(self, path: str | PathLike[str]) -> None:
        """Write the table to ``path`` (an .npz archive, written to exactly that name)."""
        n = 1 << self._bits
        counts = (
            np.stack([h.counts for h in self._hists])
            if self._hists
            else np.zeros((0, n, n, n), np.int64)
        )
        with open(path, "wb") as f:
            np.savez_compressed(
                f,
                version=np.int64(_FORMAT_VERSION),
                bits=np.int64(self._bits),
                names=np.array(self._names, dtype="U64"),
                counts=counts,
                min_count=np.array([h.min_count for h in self._hists], np.int64),
                grow=np.array([h.grow for h in self._hists], np.int64),
            )

    @classmethod
    def load(cls, path: str | PathLike[str]) -> ColourTable:
        """Read a table written by ``save``."""
        try:
            with np.load(path, allow_pickle=False) as z:
                data: Mapping[str, np.ndarray] = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise ValueError(f"cannot read colour table {path!s}: {exc}") from None
        missing = {"version", "bits", "names", "counts", "min_count", "grow"} - set(data)
        if missing:
            raise ValueError(f"colour table {path!s} lacks {sorted(missing)}")
        if int(data["version"]) != _FORMAT_VERSION:
            version = int(data["version"])
            raise ValueError(f"colour table {path!s} has format {version}, expected {_FORMAT_VERSION}")
        names = [str(s) for s in data["names"]]
        if not (len(names) == len(data["counts"]) == len(data["min_count"]) == len(data["grow"])):
            raise ValueError(f"colour table {path!s} is inconsistent")
        hists = [
            ColourHistogram(name, counts, min_count=int(mc), grow=int(g))
            for name, counts, mc, g in zip(names, data["counts"], data["min_count"], data["grow"])
        ]
        table = cls(hists)
        if hists and table.bits != int(data["bits"]):
            raise ValueError(f"colour table {path!s} is inconsistent")
        return table

    def __repr__(self) -> str:
        return f"ColourTable(names={self._names}, bits={self._bits})"
