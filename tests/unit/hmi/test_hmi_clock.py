"""The site clock estimate (`hmi.clock`)."""

from hmi.clock import SiteClock


def test_offset_from_the_latest_message() -> None:
    clock = SiteClock()
    assert clock.now(1000.0) == 1000.0
    clock.observe(5.0, 1000.0)  # a simulated clock at 5 s
    assert clock.now(1002.5) == 7.5
    clock.observe(10.0, 1005.1)
    assert clock.offset_s == 10.0 - 1005.1


def test_weak_observations_only_until_a_strong_one() -> None:
    clock = SiteClock()
    clock.observe(50.0, 1000.0, strong=False)
    assert clock.now(1000.0) == 50.0
    clock.observe(60.0, 1000.0)
    clock.observe(20.0, 1001.0, strong=False)  # a republished old SignalState
    assert clock.now(1001.0) == 61.0
