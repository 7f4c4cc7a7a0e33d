"""Test-wide settings: headless rendering before anything imports MuJoCo."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

# Property tests draw their examples deterministically, so a run is reproducible.
from hypothesis import settings  # noqa: E402

settings.register_profile("activecatch", derandomize=True, deadline=None)
settings.load_profile("activecatch")
