"""A round as a state machine with a way home (the engine of the game of catch, 4.8).

:func:`run_states` enters states, polls them between short advances of
simulated time, applies each state's time-out and the round's overall limit,
and never loops without time moving on. It knows nothing of the twin: the game
(``behaviours.game``) gives it the states, and a test drives it with fakes.
Time is the caller's simulated time; nothing reads the wall clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

#: A round's two ends: nothing left to do, or unable to finish (with a cause).
STUCK, DONE = "stuck", "done"


@dataclass
class State:
    """One state: ``enter(t)`` once on entry (it may run the world itself, bounded by
    its own time-outs), ``poll(t)`` after every advance: the next state's name, or None
    to stay. ``timeout`` s after entry the machine goes to ``way_home``."""

    name: str
    timeout: float
    poll: Callable[[float], str | None]
    enter: Callable[[float], None] | None = None
    way_home: str = "recover"


@dataclass
class RoundOutcome:
    status: str  # DONE or STUCK
    cause: str | None
    t_start: float
    t_end: float
    trace: list = field(default_factory=list)  # (t, state entered)
    events: list = field(default_factory=list)  # (t, what happened)


class Machine:
    """Where a round's states put their notes: ``cause`` (why the round cannot
    finish) and ``events``."""

    def __init__(self) -> None:
        self.cause: str | None = None
        self.events: list = []

    def fail(self, t: float, cause: str, to: str = "recover") -> str:
        if self.cause is None:
            self.cause = cause
        self.events.append((t, cause))
        return to


def run_states(states: dict[str, State], start: str, clock: Callable[[], float], advance: Callable[[float], None],
               machine: Machine | None = None, step: float = 0.02, round_limit: float = 150.0,
               max_transitions: int = 200) -> RoundOutcome:
    """Run the states from ``start`` to DONE or STUCK (see the module docstring).

    ``advance(dt)`` moves the world on by ``dt`` s; ``clock()`` reads its time.
    Guarantees an end: each state's time-out, the round's ``round_limit`` (s of
    simulated time), at most ``max_transitions`` state changes, and a clock that
    does not move on ends the round ``stuck``.
    """
    m = machine if machine is not None else Machine()
    t0 = clock()
    out = RoundOutcome(STUCK, None, t0, t0)
    name = start
    transitions = 0
    max_polls = int(math.ceil(round_limit / step)) + 10 * max_transitions + 10

    def finish(status: str) -> RoundOutcome:
        out.status = status
        out.cause = None if status == DONE else (m.cause or "unknown")
        out.t_end = clock()
        out.events = list(m.events)
        return out

    polls = 0
    while True:
        if name in (DONE, STUCK):
            return finish(name)
        if name not in states:
            m.fail(clock(), f"no state {name!r}")
            return finish(STUCK)
        st = states[name]
        transitions += 1
        if transitions > max_transitions:
            m.fail(clock(), f"more than {max_transitions} state changes in one round")
            return finish(STUCK)
        t_enter = clock()
        out.trace.append((t_enter, name))
        if st.enter is not None:
            st.enter(t_enter)
        nxt = None
        while nxt is None:
            t = clock()
            polls += 1
            if t - t0 > round_limit or polls > max_polls:
                why = (f"round limit {round_limit:.0f} s reached in state {name}" if t - t0 > round_limit
                       else f"the clock stopped in state {name}")
                m.fail(t, why)
                return finish(STUCK)
            if t - t_enter > st.timeout:
                m.events.append((t, f"time-out in {name} after {st.timeout:.1f} s"))
                nxt = STUCK if name == "recover" else st.way_home
                if nxt in ("recover", STUCK) and m.cause is None:
                    m.cause = f"time-out in {name}"
                break
            nxt = st.poll(t)
            if nxt is None:
                t_before = clock()
                advance(step)
                if clock() <= t_before:
                    m.fail(clock(), f"the clock stopped in state {name}")
                    return finish(STUCK)
        name = nxt
