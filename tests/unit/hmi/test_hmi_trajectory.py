"""Vehicle history and the advised path ahead (`hmi.trajectory`)."""

import itertools
import math

from hypothesis import given
from hypothesis import strategies as st

from hmi.trajectory import Trajectory, advised_path
from services.contract import Advisory, Profile


def _advisory(**kw: object) -> Advisory:
    base: dict[str, object] = {
        "vehicle_id": "ego",
        "timestamp": 100.0,
        "sample_timestamp": 99.9,
        "warning": "green",
        "reason": "ok",
        "mode": "mtla",
        "road_id": "corridor",
        "s_m": 50.0,
        "v_ref_mps": 12.0,
        "compute_ms": 1.0,
    }
    base.update(kw)
    return Advisory.model_validate(base)


def test_trajectory_skips_close_and_out_of_order_points() -> None:
    tr = Trajectory(max_points=100, min_dt_s=0.2)
    assert tr.add(0.0, 0.0)
    assert not tr.add(0.1, 1.0)  # closer than min_dt
    assert tr.add(0.3, 3.0)
    assert not tr.add(0.2, 2.0)  # out of order
    assert tr.points() == [(0.0, 0.0), (0.3, 3.0)]


def test_trajectory_restarts_when_the_clock_goes_back() -> None:
    tr = Trajectory(restart_back_s=5.0)
    tr.add(100.0, 500.0)
    assert tr.add(10.0, 0.0)
    assert tr.points() == [(10.0, 0.0)]


def test_trajectory_is_bounded_and_trimmed() -> None:
    tr = Trajectory(max_points=50, min_dt_s=0.0)
    for k in range(200):
        tr.add(float(k), float(k))
    assert len(tr) == 50
    tr.trim(180.0)
    assert tr.points()[0] == (180.0, 180.0)


@given(st.integers(2, 2000), st.integers(2, 300))
def test_thinned_points_keep_first_and_last(n: int, max_points: int) -> None:
    tr = Trajectory(max_points=5000, min_dt_s=0.0)
    for k in range(n):
        tr.add(float(k), 2.0 * k)
    pts = tr.points(max_points=max_points)
    assert len(pts) <= max(max_points, 2)
    assert pts[0] == (0.0, 0.0) and pts[-1] == (n - 1.0, 2.0 * (n - 1))
    assert all(a[0] < b[0] for a, b in itertools.pairwise(pts))


def test_v_ref_extrapolation_is_a_line_at_v_ref() -> None:
    kind, path = advised_path(_advisory(), horizon_s=10.0)
    assert kind == "v-ref"
    assert path == [(99.9, 50.0), (109.9, 170.0)]


def test_v_ref_extrapolation_stops_at_the_road_end() -> None:
    kind, path = advised_path(_advisory(s_m=1440.0), horizon_s=60.0, road_length_m=1500.0)
    assert kind == "v-ref"
    assert path[-1][1] == 1500.0
    assert math.isclose(path[-1][0], 99.9 + 5.0)


def test_profile_is_integrated_with_the_trapezoidal_rule() -> None:
    prof = Profile(dt_s=1.0, v_mps=[10.0, 12.0, 14.0], a_mps2=[2.0, 2.0, 0.0])
    kind, path = advised_path(_advisory(profile=prof), horizon_s=60.0)
    assert kind == "profile"
    assert path == [(99.9, 50.0), (100.9, 61.0), (101.9, 74.0)]


def test_no_position_no_path() -> None:
    assert advised_path(_advisory(s_m=None), 10.0) == ("none", [])
    assert advised_path(_advisory(v_ref_mps=None), 10.0) == ("none", [])


@given(
    st.lists(st.floats(0.0, 40.0), min_size=1, max_size=60),
    st.floats(0.05, 2.0),
    st.floats(0.0, 1500.0),
    st.floats(1.0, 120.0),
)
def test_profile_path_is_monotone_and_bounded(
    v: list[float], dt: float, s0: float, horizon: float
) -> None:
    prof = Profile(dt_s=dt, v_mps=v, a_mps2=[0.0] * len(v))
    kind, path = advised_path(_advisory(profile=prof, s_m=s0), horizon, road_length_m=1500.0)
    assert kind == "profile"
    assert path[0] == (99.9, s0)
    assert all(b[0] > a[0] and b[1] >= a[1] for a, b in itertools.pairwise(path))
    assert path[-1][1] <= max(1500.0, s0) + 1e-9
    assert path[-1][0] <= 99.9 + horizon + 1e-6
