"""The thesis's repeatability accounting (5.2), applied to a campaign's results.

The thesis's 70-80 % (53 of 75) comes from a repeatability test: "Tosses were made to
the same general area of the WAM's workspace, with all of the final catch points lying
within a two foot cube", and "in every failed attempt, the ball impacted the end
effector or occasionally passed through the closing fingers" (5.2). Every toss it
counted was one the arm went for, to one region. A campaign of the twin draws its
tosses over the whole catch region of the thrower (``sim.thrower.ThrowerParams``):
catch points from 0.25 to 1 m out and at every height the workspace allows, and tosses
the planner judges uncatchable (4.4). Its raw success rate therefore counts tosses the
thesis's test had none of.

``repeatability(results)`` counts a campaign's lines the way the thesis's test counted
its tosses:

* an **attempt** is a toss the arm went for: it has a final catch point and was not
  judged uncatchable (a toss that raised an error is no attempt either);
* the **area** is a cube of two feet (0.6096 m), its edges along the WAM frame's axes,
  centred on the per-axis median of the attempts' final catch points: the campaign's
  "same general area", chosen from where the tosses went, never from which were caught;
* the rate is caught attempts in the cube over attempts in the cube, with its Wilson
  95 % interval, the misses by mode and the longest run of catches among those
  attempts in campaign order (the thesis's run had "a lengthy sequence of 14").

Final catch points are ``catch_point_wam`` of ``experiments.catch.summarise``: the
planned point at the catch time (m, WAM frame).
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

#: the thesis's "two foot cube" of final catch points (5.2), m
CUBE_SIDE = 0.6096

#: the failure mode of a toss the planner would not go for (4.4)
UNCATCHABLE = "judged uncatchable"


def is_attempt(line: dict) -> bool:
    """Whether the arm went for this toss: a final catch point, not judged uncatchable, no error."""
    return line.get("catch_point_wam") is not None and line.get("failure_mode") != UNCATCHABLE \
        and "error" not in line


#: the fields of a result line that ``is_attempt`` reads
ATTEMPT_FIELDS = ("catch_point_wam", "failure_mode", "error")


def keep_fields(lines: Iterable[dict], fields: Iterable[str]) -> list[dict]:
    """Each line with only ``fields`` (those it has): the few a summary reads, so that the
    summary of a long campaign does not hold all its lines at once (``campaign.ResultLines``)."""
    fields = tuple(fields)
    return [{k: line[k] for k in fields if k in line} for line in lines]


def in_cube(points_wam: np.ndarray, centre_wam: Sequence[float], side: float = CUBE_SIDE) -> np.ndarray:
    """Which of the (n, 3) points (m, WAM frame) lie in the axis-aligned cube of edge ``side`` at ``centre_wam``."""
    if not side > 0.0:
        raise ValueError(f"the cube's side must be positive, got {side!r}")
    P = np.asarray(points_wam, dtype=float).reshape(-1, 3)
    return np.all(np.abs(P - np.asarray(centre_wam, dtype=float)) <= 0.5 * side, axis=1)


def repeatability(results: Iterable[dict], side: float = CUBE_SIDE,
                  centre_wam: Sequence[float] | None = None) -> dict:
    """The campaign's lines counted as the thesis's repeatability test counted its tosses (5.2).

    ``centre_wam``: the cube's centre (m, WAM frame); by default the per-axis median of
    the attempts' final catch points. Returns the attempts, the cube, the attempts in it,
    how many of those were caught, their success rate (None if there are none) with its
    Wilson 95 % interval, their misses by mode and by where the ball first met the hand
    (``campaign.miss_contact``) and their longest run of catches.
    """
    from activecatch.experiments.campaign import count_misses, longest_run, wilson_interval

    lines = keep_fields(results, ("index", "caught", "first_hand_contact", *ATTEMPT_FIELDS))
    lines.sort(key=lambda r: r.get("index", 0))  # campaign order, for the run of catches
    attempts = [r for r in lines if is_attempt(r)]
    out = {"tosses": len(lines), "attempts": len(attempts), "cube_side_m": float(side)}
    if not attempts:
        return {**out, "cube_centre_wam": None, "in_cube": 0, "caught": 0, "success_rate": None,
                "ci95": None, "misses_by_mode": {}, "misses_by_contact": {}, "longest_catch_run": 0}
    P = np.array([r["catch_point_wam"] for r in attempts], dtype=float)
    centre = np.median(P, axis=0) if centre_wam is None else np.asarray(centre_wam, dtype=float)
    inside = [r for r, keep in zip(attempts, in_cube(P, centre, side)) if keep]
    caught = sum(bool(r["caught"]) for r in inside)
    misses, contacts = count_misses(inside)
    n = len(inside)
    return {
        **out,
        "cube_centre_wam": [float(c) for c in centre],
        "in_cube": n,
        "caught": caught,
        "success_rate": caught / n if n else None,
        "ci95": list(wilson_interval(caught, n)) if n else None,
        "misses_by_mode": misses,
        "misses_by_contact": contacts,
        "longest_catch_run": longest_run(bool(r["caught"]) for r in inside),
    }
