"""The multi-rate runtime: physics steps and blocks running at their own rates.

The thesis's VMEbus system ran its blocks on separate processors at fixed
rates (2.2): low-level servo 2 kHz, eye control 400 Hz, arm control 200 Hz,
with the cameras at 60 Hz (2.1.2). Here one physics step is one servo period
(0.5 ms) and each block fires on the first physics tick at or after its next
scheduled time, so blocks whose rate divides 2 kHz fire exactly on their
period and the 60 Hz cameras fire within half a millisecond of theirs.
Time is simulated time: ticks are integers, times are ``tick * dt``.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from activecatch.config import DEFAULT, Rates

T = TypeVar("T")


@dataclass
class PeriodicSchedule:
    """Fires on the first tick whose time is at or after ``n * period + offset``."""

    period: float
    dt: float
    offset: float = 0.0
    _n: int = 0

    def __post_init__(self) -> None:
        if self.period <= 0 or self.dt <= 0:
            raise ValueError("period and dt must be positive")
        if self.period < self.dt * (1 - 1e-9):
            raise ValueError(f"period {self.period} s is shorter than the physics step {self.dt} s")
        self.next_tick = self._tick_of(self._n)

    def _tick_of(self, n: int) -> int:
        return math.ceil((n * self.period + self.offset) / self.dt - 1e-9)

    def start_at(self, tick: int) -> None:
        """Skip the firings that fall before ``tick`` (a block added mid-run)."""
        while self.next_tick < tick:
            self._n += 1
            self.next_tick = self._tick_of(self._n)

    def due(self, tick: int) -> bool:
        """True (once per period) when the block should run at this tick."""
        if tick >= self.next_tick:
            self._n += 1
            self.next_tick = self._tick_of(self._n)
            return True
        return False


@dataclass
class Block:
    """A periodic block: ``update(t)`` is called at its rate with the tick's time."""

    name: str
    rate_hz: float
    update: Callable[[float], Any]
    offset: float = 0.0


class DelayLine(Generic[T]):
    """Items released at their own time stamps (e.g. vision packets that
    arrive ``latency`` after their image was taken). Ties keep push order."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, T]] = []
        self._count = itertools.count()

    def push(self, t_release: float, item: T) -> None:
        heapq.heappush(self._heap, (t_release, next(self._count), item))

    def pop_ready(self, t: float) -> list[T]:
        out = []
        while self._heap and self._heap[0][0] <= t + 1e-12:
            out.append(heapq.heappop(self._heap)[2])
        return out

    def __len__(self) -> int:
        return len(self._heap)


@dataclass
class MultiRateLoop:
    """Runs blocks at their rates around the physics.

    At each tick the due blocks run in the order they were added (sensing and
    control blocks first; what they command is applied by the physics), then
    the world advances. Between ticks where no block is due the physics is
    advanced in one call (``advance(n)``), so a slow block costs nothing at
    the ticks where it does not run.
    """

    physics_step: Callable[[], None]
    rates: Rates = field(default_factory=lambda: DEFAULT.rates)
    advance: Callable[[int], None] | None = None
    tick: int = 0
    _blocks: list[tuple[Block, PeriodicSchedule]] = field(default_factory=list)

    @property
    def dt(self) -> float:
        return self.rates.physics_dt

    @property
    def time(self) -> float:
        return self.tick * self.dt

    def add(self, block: Block) -> Block:
        if block.rate_hz > self.rates.servo_hz * (1 + 1e-9):
            raise ValueError(f"block {block.name!r} at {block.rate_hz} Hz is faster than the physics step")
        schedule = PeriodicSchedule(1.0 / block.rate_hz, self.dt, block.offset)
        schedule.start_at(self.tick)
        self._blocks.append((block, schedule))
        return block

    def add_block(self, name: str, rate_hz: float, update: Callable[[float], Any], offset: float = 0.0) -> Block:
        return self.add(Block(name, rate_hz, update, offset))

    def remove(self, name: str) -> None:
        self._blocks = [(b, s) for b, s in self._blocks if b.name != name]

    def _run_due(self) -> None:
        tick = self.tick
        t = tick * self.rates.physics_dt
        for block, schedule in self._blocks:
            # schedule.due(tick), inlined: this runs at every block tick
            if tick >= schedule.next_tick:
                schedule._n += 1
                schedule.next_tick = schedule._tick_of(schedule._n)
                block.update(t)

    def _advance(self, n: int) -> None:
        if self.advance is not None:
            self.advance(n)
        else:
            for _ in range(n):
                self.physics_step()
        self.tick += n

    def step(self) -> None:
        """Run the blocks due now, then advance one physics step."""
        self._run_due()
        self._advance(1)

    def run_until(self, t_end: float, stop: Callable[[], bool] | None = None) -> None:
        """Advance until simulated time reaches ``t_end`` (or ``stop()`` is
        true, checked after each advance)."""
        end_tick = math.ceil(t_end / self.dt - 1e-9)
        while self.tick < end_tick:
            self._run_due()
            nxt = end_tick
            for _, schedule in self._blocks:
                if schedule.next_tick < nxt:
                    nxt = schedule.next_tick
            self._advance(max(1, nxt - self.tick))
            if stop is not None and stop():
                break
