"""Behaviours: sequences of the stack's blocks (3.4, 3.5, 4). ``servo``: visual servo on a still blob (3.4.2)."""

from activecatch.behaviours.servo import EyeServo, ServoResult, ServoSession, gravity_models

__all__ = ["EyeServo", "ServoResult", "ServoSession", "gravity_models"]
