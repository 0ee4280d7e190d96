"""The localization filter: exact fixes pass through, noise is damped, a slow or standing
vehicle follows its odometry, no reversing, resets on road change and gaps."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.advisory.localization import LocalizationFilter, LocalizationParams


def test_exact_fixes_pass_through() -> None:
    f = LocalizationFilter()
    for k in range(100):
        t = 0.1 * k
        s_true = 3.0 + 11.0 * t + 0.5 * 1.0 * t * t
        v = 11.0 + 1.0 * t
        assert f.update("r", s_true, t, v) == pytest.approx(s_true, abs=1e-9)


def test_standing_vehicle_does_not_creep_past_the_line() -> None:
    """σ = 3 m noise around a vehicle standing 1 m before a stop line at 300 m."""
    rng = np.random.default_rng(1)
    f = LocalizationFilter()
    f.update("r", 299.0, 0.0, 0.0)
    worst = max(f.update("r", 299.0 + rng.normal(0, 3.0), 0.1 * k, 0.0) for k in range(1, 600))
    assert worst == 299.0


def test_noise_is_damped_while_moving() -> None:
    rng = np.random.default_rng(2)
    f = LocalizationFilter()
    raw, filt = [], []
    for k in range(400):
        t = 0.1 * k
        s_true = 10.0 * t
        meas = s_true + rng.normal(0, 3.0)
        raw.append(meas - s_true)
        filt.append(f.update("r", meas, t, 10.0) - s_true)
    assert np.std(filt[50:]) < 0.5 * np.std(raw[50:])


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(0, 20)), min_size=2, max_size=60))
def test_never_reverses(steps: list[tuple[float, float]]) -> None:
    f = LocalizationFilter()
    prev = f.update("r", 100.0, 0.0, 5.0)
    for k, (noise, v) in enumerate(steps, start=1):
        s = f.update("r", 100.0 + noise, 0.1 * k, v)
        assert s >= prev
        prev = s


def test_resets_on_road_change_gap_and_time_going_back() -> None:
    f = LocalizationFilter()
    f.update("a", 50.0, 0.0, 10.0)
    assert f.update("b", 5.0, 0.1, 10.0) == 5.0
    assert f.update("b", 400.0, 10.0, 10.0) == 400.0
    assert f.update("b", 20.0, 1.0, 10.0) == 20.0


def test_a_creeping_vehicle_is_tracked_by_odometry() -> None:
    """Creeping at 0.2-1 m/s towards a line with σ = 3 m GPS noise: s follows the CAN odometry."""
    rng = np.random.default_rng(3)
    f = LocalizationFilter()
    s_true, v = 280.0, 1.0
    f.update("r", s_true, 0.0, v)
    for k in range(1, 100):
        v_new = max(0.2, v - 0.01)
        s_true += 0.5 * (v + v_new) * 0.1
        v = v_new
        s = f.update("r", s_true + rng.normal(0, 3.0), 0.1 * k, v)
        assert s == pytest.approx(s_true, abs=1e-9)


def test_bad_params_are_refused() -> None:
    with pytest.raises(ValueError, match="gain"):
        LocalizationParams(gain=0.0)
