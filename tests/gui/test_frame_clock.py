"""The window's frame clock keeps its grid: a late tick is followed at once, a blocked window starts anew."""

from __future__ import annotations

from gui.frame_clock import FrameClock


def test_ticks_stay_on_the_grid_when_some_overrun_and_restart_after_a_block(qapp):
    clock_s = [100.0]  # the clock the frame clock reads: advanced by the ticks' costs
    costs = iter([0.005, 0.020, 0.005, 0.020, 0.300, 0.005])  # cheap and dear ticks, then a 300 ms block

    def tick() -> None:
        clock_s[0] += next(costs)

    clock = FrameClock(0.016, tick, clock=lambda: clock_s[0])
    clock.start()
    assert clock._timer.interval() == 16 and clock.active
    armed = []
    for due in (100.016, 100.032, 100.048, 100.064, 100.080, 100.096):
        clock_s[0] = max(clock_s[0], due)  # the timer fires at its due time, or at once when late
        clock._fire()
        armed.append(clock._timer.interval())
    # 16 -> 21 ms (cheap tick, armed for 32); 32 -> 52 (dear: 48 is past, at once); 52 -> 57 (armed
    # for 64, 7 ms on); 64 -> 84 (80 is past: at once); 84 -> 384 (blocked: one tick at once, and a
    # new grid from there: 384 -> 389, armed for 400), not a burst of catch-up ticks
    assert armed == [11, 0, 7, 0, 0, 11]
    clock.stop()
    assert not clock.active


def test_a_tick_that_raises_does_not_stop_the_clock(qapp):
    def tick() -> None:
        raise RuntimeError("a bad tick")

    clock = FrameClock(0.016, tick)
    clock.start()
    try:
        clock._fire()
    except RuntimeError:
        pass
    assert clock.active
    clock.stop()


def test_a_tick_that_stops_the_clock_is_the_last(qapp):
    clock = FrameClock(0.016, lambda: clock.stop())
    clock.start()
    clock._fire()
    assert not clock.active
