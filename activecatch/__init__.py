"""activecatch: robotic catching with active vision, after Hong (MIT, 1995).

A MuJoCo digital twin of the lab (WAM arm, Talon hand, two Fast Eye Gimbals,
cameras, room, thrower, ball) and the control stack that runs on it through
hardware interfaces.
"""

import os as _os

# Headless rendering: EGL unless the user chose a backend (osmesa is the fallback).
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
