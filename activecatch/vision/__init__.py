"""Vision: the blob-detector boards (2.3) and the packet format every vision path emits."""

from activecatch.vision.board import (
    BoardClock,
    BoardParams,
    FrameContent,
    VisionBoard,
    analyse_mask,
    blob_from_moments,
    boundary_length,
    compute_time,
    find_blobs,
    serial_time,
)
from activecatch.vision.colour import MAX_COLOURS, ColourHistogram, ColourTable, lut_index
from activecatch.vision.packet import MAX_BLOBS, Blob, BlobPacket

__all__ = [
    "MAX_BLOBS",
    "MAX_COLOURS",
    "Blob",
    "BlobPacket",
    "BoardClock",
    "BoardParams",
    "ColourHistogram",
    "ColourTable",
    "FrameContent",
    "VisionBoard",
    "analyse_mask",
    "blob_from_moments",
    "boundary_length",
    "compute_time",
    "find_blobs",
    "lut_index",
    "serial_time",
]
