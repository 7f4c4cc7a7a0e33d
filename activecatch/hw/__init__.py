"""Hardware interfaces between the control stack and the world."""

from activecatch.hw.interfaces import Arm, Gimbal, Hand, JointDevice, JointState, VisionLink

__all__ = ["Arm", "Gimbal", "Hand", "JointDevice", "JointState", "VisionLink"]
