"""Hardware interfaces: the only way the control stack touches the world.

The twin (``activecatch.sim.twin``) is the first implementation; a driver for
real hardware would be a second. Interfaces are deliberately small and sit at
the level the thesis's VMEbus software saw (2.2): joint sensors in, motor
torques out, vision packets in. Every reading carries the time it was taken.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from activecatch.vision.packet import BlobPacket


@dataclass(frozen=True)
class JointState:
    """Joint sensor reading at time ``t`` (s): positions (rad) as the
    encoders/resolvers report them and velocities (rad/s) as the I/O board
    estimates them from those positions."""

    t: float
    q: np.ndarray
    qd: np.ndarray


@runtime_checkable
class JointDevice(Protocol):
    """A group of torque-driven joints with position sensors."""

    joint_names: tuple[str, ...]
    torque_limit: np.ndarray  # N m, per joint, symmetric

    def read(self) -> JointState:
        """The latest sensor reading."""

    def command(self, tau: np.ndarray) -> None:
        """Joint torques (N m) to hold until the next command; saturated to
        ``torque_limit`` by the device."""


class Arm(JointDevice, Protocol):
    """The WAM: 4 joints ``wam_j1``..``wam_j4`` (2.1.1)."""


class Hand(JointDevice, Protocol):
    """The Talon: ``talon_forearm``, ``talon_finger1``, ``talon_finger2`` (2.1.3)."""


class Gimbal(JointDevice, Protocol):
    """One Fast Eye Gimbal: tilt and pan (2.1.2)."""


@runtime_checkable
class VisionLink(Protocol):
    """The serial links from the two vision boards (2.3)."""

    def receive(self, t: float) -> list[BlobPacket]:
        """Packets that have arrived by time ``t`` and were not yet received,
        oldest arrival first."""
