"""Runnable scenarios behind ``activecatch experiment NAME``.

Each experiment module has ``run(out_dir, seed=0, **options) -> dict`` that
writes ``summary.json`` and its figures into ``out_dir`` and returns the summary.
"""

from __future__ import annotations

import importlib

#: CLI name -> (module, what it reproduces, whether it takes --rendered)
EXPERIMENTS: dict[str, tuple[str, str, bool]] = {
    "floor-map": ("floor_map", "map a 6-ft floor lattice with the eyes (3.2.4)", True),
    "calibrate": ("calibrate", "the 13-point FEG/WAM cross calibration (3.3.2, 6.2.1)", True),
    "eye-control": ("eye_control", "PD/PID/feed-forward/adaptive FEG control on eqs. 3.17-3.18 (3.1.4)", False),
    "delay": ("delay", "measure the vision latency by a phase shift (3.4.3)", False),
    "tracking-limit": ("tracking_limit", "fastest ball the eyes keep in view at 1 m (3.4.3)", False),
    "grasp-sort": ("grasp_sort", "find floor objects with the eyes, pick them up and sort them into 4 bins (3.5, Fig. 3-12)", True),
    "hand-tolerance": ("hand_tolerance", "the hand's position and timing tolerance with a perfect prediction (5.3.1)", False),
    "snatch-vs-catch": ("snatch_vs_catch", "snatching against catching on the same seeded tosses (5.1, 5.2)", False),
    "arm-control": ("arm_control", "adaptive, feed-forward and PD arm control on the same tosses: catches and tracking error (4.1.2, 5.2)", False),
    "cable-stiffness": ("cable_stiffness", "the arm's cables as springs: catches and tracking against their stiffness (2.1.1, 5.1)", False),
    "toss-speed": ("toss_speed", "farther and flatter tosses, with the eyes and the true flight (5.2, 6.2.2)", False),
    "estimation-budget": ("estimation_budget", "the same tosses with the true flight, the true positions and the eyes: where the misses come from", False),
}


def load(name: str):
    """The experiment module for a CLI name."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; choose from {', '.join(sorted(EXPERIMENTS))}")
    return importlib.import_module(f"activecatch.experiments.{EXPERIMENTS[name][0]}")
