import pytest

from airship_common.clock import ManualClock, WallClock


def test_manual_clock_moves_only_forward() -> None:
    clock = ManualClock(1.5)
    clock.advance(0.25)
    assert clock.now() == pytest.approx(1.75)
    with pytest.raises(ValueError):
        clock.advance(-0.1)
    with pytest.raises(ValueError):
        clock.set(1.0)


def test_wall_clock_scales_elapsed_time() -> None:
    clock = WallClock(speedup=1000.0)
    t0 = clock.now()
    import time

    time.sleep(0.01)
    assert clock.now() - t0 >= 10.0 * 0.9
