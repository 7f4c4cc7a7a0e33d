"""FEG/WAM calibration: the thesis's one-DOF fit and the full rigid fit (fit, 3.3, 6.2.1)
and the direct per-camera mapping from FEG joint space to WAM space (direct, 6.2.1)."""

from activecatch.calibration.direct import CameraCalibration, calibrate_camera, calibrate_direct, triangulate_wam
from activecatch.calibration.fit import fit_errors, fit_planar, fit_rigid

__all__ = [
    "CameraCalibration",
    "calibrate_camera",
    "calibrate_direct",
    "fit_errors",
    "fit_planar",
    "fit_rigid",
    "triangulate_wam",
]
