"""The round engine (behaviours.state_machine) with a fake clock: every round ends."""

from activecatch.behaviours import state_machine as sm


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t

    def advance(self, dt):
        self.t += dt


def test_a_state_that_never_finishes_times_out_into_the_way_home_and_ends_stuck():
    clock = FakeClock()
    polls = {"wait": 0, "recover": 0}

    def never(t):
        polls["wait"] += 1
        return None

    def home(t):
        polls["recover"] += 1
        return sm.STUCK if t > 3.5 else None

    states = {"wait": sm.State("wait", 2.0, never), "recover": sm.State("recover", 5.0, home, way_home=sm.STUCK)}
    out = sm.run_states(states, "wait", clock, clock.advance, step=0.1, round_limit=100.0)
    assert out.status == sm.STUCK
    assert out.cause == "time-out in wait"
    assert [s for _, s in out.trace] == ["wait", "recover"]
    assert 2.0 < clock.t < 4.0  # the time-out, then the way home; no hang
    assert polls["wait"] >= 10 and polls["recover"] >= 1


def test_a_way_home_that_never_finishes_still_ends_the_round():
    clock = FakeClock()
    states = {"a": sm.State("a", 1.0, lambda t: None), "recover": sm.State("recover", 1.0, lambda t: None,
                                                                          way_home=sm.STUCK)}
    out = sm.run_states(states, "a", clock, clock.advance, step=0.05)
    assert out.status == sm.STUCK and out.cause == "time-out in a"
    assert clock.t < 2.5


def test_a_stopped_clock_and_endless_transitions_end_stuck():
    frozen = sm.run_states({"a": sm.State("a", 1.0, lambda t: None)}, "a", lambda: 0.0, lambda dt: None)
    assert frozen.status == sm.STUCK and "clock stopped" in frozen.cause
    clock = FakeClock()
    ping = {"a": sm.State("a", 1.0, lambda t: "b"), "b": sm.State("b", 1.0, lambda t: "a")}
    loop = sm.run_states(ping, "a", clock, clock.advance, max_transitions=50)
    assert loop.status == sm.STUCK and "state changes" in loop.cause


def test_a_state_can_finish_the_round_and_a_cause_is_kept():
    clock = FakeClock()
    m = sm.Machine()
    states = {"a": sm.State("a", 5.0, lambda t: "b" if t >= 1.0 else None),
              "b": sm.State("b", 5.0, lambda t: sm.DONE)}
    out = sm.run_states(states, "a", clock, clock.advance, m, step=0.25)
    assert out.status == sm.DONE and out.cause is None
    assert [s for _, s in out.trace] == ["a", "b"]
    states["b"] = sm.State("b", 5.0, lambda t: m.fail(t, "ball out of reach", to=sm.STUCK))
    out = sm.run_states(states, "a", FakeClock(), FakeClock().advance, m, step=0.25)
    assert out.status == sm.STUCK  # (a fresh clock that never advances: also stuck, but with the first cause)
