"""Estimation: toss trigger (4.2.1), ball-path fits (4.2.2, B.1) and trackers.

* ``TossTrigger`` detects the release from the ball's height and radial distance (4.2.1);
  ``FlightTrigger`` also from free fall seen over a few samples, for flat tosses (not in the thesis).
* ``ParabolicFit`` is the thesis's recursive least-squares parabola (eq. 4.1, B.1).
* ``DragFit`` is a drag-aware predictor for the "improved" policy (not in the thesis).
"""

from activecatch.estimation.drag_fit import DragFit, drag_constant, simulate_drag
from activecatch.estimation.parabolic import ParabolicFit
from activecatch.estimation.trigger import FlightTrigger, TossTrigger

__all__ = ["DragFit", "FlightTrigger", "ParabolicFit", "TossTrigger", "drag_constant", "simulate_drag"]
