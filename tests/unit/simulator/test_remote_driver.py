"""Advisories received over Zenoh as the simulator's advice (`simulator.remote_driver`)."""

from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.advisory.nmpc import NmpcResult
from services.contract.models import Advisory, Profile, Reason, Target
from simulator.drivers.base import Advice, Observation
from simulator.drivers.mtla import AdviceFollower
from simulator.drivers.nmpc import NmpcFollower
from simulator.edge import EdgeStats, VehicleMessage
from simulator.remote_driver import RemoteDriver, advice_from_advisory, vehicle_half
from simulator.runner import RunConfig, run_vehicle

from .conftest import ScenarioFactory


def advisory(**fields: object) -> Advisory:
    base: dict[str, object] = {
        "vehicle_id": "ego",
        "timestamp": 12.3,
        "sample_timestamp": 12.3,
        "warning": "green",
        "reason": "ok",
        "mode": "mtla",
        "road_id": "r",
        "s_m": 40.0,
        "v_ref_mps": 12.0,
        "a_ref_mps2": 0.5,
        "targets": [
            Target(signal_id="TL1", s_m=150.0, green_index=1, window=(20.0, 30.0)),
            Target(signal_id="TL2", s_m=300.0, green_index=2, window=(60.0, 70.0)),
        ],
        "compute_ms": 0.2,
    }
    base.update(fields)
    return Advisory.model_validate(base)


def test_an_mtla_advisory_is_the_advice_the_follower_takes() -> None:
    adv = advice_from_advisory(advisory(), sample_t_s=2.3)
    assert adv is not None
    assert adv.sample_t_s == 2.3  # the scenario time of the fix, not the published stamp
    assert (adv.warning, adv.reason, adv.v_ref_mps, adv.a_ref_mps2) == ("green", "ok", 12.0, 0.5)
    assert adv.targets == ("TL1", "TL2")
    assert adv.profile_dt_s is None and adv.profile_a_mps2 == () and adv.detail is None


def test_inactive_or_stale_advisories_are_advice_without_a_reference() -> None:
    for reason in (Reason.INACTIVE, Reason.STALE_SPAT, Reason.NO_FEASIBLE):
        adv = advice_from_advisory(
            advisory(reason=reason.value, warning="none", v_ref_mps=None, a_ref_mps2=None,
                     targets=[]),
            1.0,
        )  # fmt: skip
        assert adv is not None and adv.v_ref_mps is None and adv.reason == reason.value


@pytest.mark.parametrize("reason", [Reason.OFF_ROAD, Reason.NO_MAP])
def test_off_road_and_no_map_carry_no_advice(reason: Reason) -> None:
    adv = advisory(reason=reason.value, warning="none", v_ref_mps=None, a_ref_mps2=None)
    assert advice_from_advisory(adv, 1.0) is None


def _triple_integrator(s0: float, v0: float, a0: float, jerks: list[float], dt: float) -> tuple:
    s, v, a = [s0], [v0], [a0]
    for j in jerks:
        s.append(s[-1] + v[-1] * dt + a[-1] * dt**2 / 2 + j * dt**3 / 6)
        v.append(v[-1] + a[-1] * dt + j * dt**2 / 2)
        a.append(a[-1] + j * dt)
    return np.array(s), np.array(v), np.array(a)


@settings(max_examples=50, deadline=None)
@given(
    st.floats(min_value=0.0, max_value=1500.0),
    st.floats(min_value=5.0, max_value=14.0),
    st.floats(min_value=-1.0, max_value=1.0),
    st.lists(st.floats(min_value=-1.5, max_value=1.5), min_size=2, max_size=40),
    st.sampled_from([0.1, 0.2]),
)
def test_an_nmpc_profile_gives_back_the_trajectory_of_the_ocp_model(
    s0: float, v0: float, a0: float, jerks: list[float], dt: float
) -> None:
    s, v, a = _triple_integrator(s0, v0, a0, jerks, dt)
    if (v < 0).any():
        return  # the contract's profile speeds are >= 0
    prof = Profile(dt_s=dt, v_mps=list(v), a_mps2=list(a))
    adv = advice_from_advisory(advisory(mode="nmpc", s_m=s0, profile=prof), sample_t_s=7.0)
    assert adv is not None and isinstance(adv.detail, NmpcResult)
    res = adv.detail
    assert res.success and res.t_s == 7.0 and res.dt_s == dt
    np.testing.assert_allclose(res.s, s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.j, jerks, rtol=0, atol=1e-9)
    assert adv.profile_a_mps2 == tuple(a) and adv.profile_dt_s == dt


def test_an_nmpc_advice_carries_the_mtla_decision_the_follower_needs() -> None:
    prof = Profile(dt_s=0.1, v_mps=[10.0, 10.1, 10.2], a_mps2=[1.0, 1.0, 1.0])
    adv = advice_from_advisory(
        advisory(mode="nmpc", profile=prof, n_green=2, v_adm_mps=(11.0, 13.0)), 4.0
    )
    assert adv is not None and isinstance(adv.detail, NmpcResult)
    mtla = adv.detail.mtla
    assert mtla is not None and mtla.active and mtla.n_green == 2
    assert [p.signal_id for p in mtla.targets] == ["TL1", "TL2"]
    assert mtla.targets[1].window == (60.0, 70.0) and mtla.v_adm_mps == (11.0, 13.0)
    assert (mtla.t_s, mtla.s_m, mtla.v_mps) == (4.0, 40.0, 10.0)
    for reason in (Reason.INACTIVE, Reason.NO_SIGNAL_DATA):
        inactive = advice_from_advisory(
            advisory(mode="nmpc", profile=prof, reason=reason.value, warning="none"), 4.0
        )
        assert inactive is not None and isinstance(inactive.detail, NmpcResult)
        assert inactive.detail.mtla is not None and not inactive.detail.mtla.active


def test_an_nmpc_fallback_is_not_a_successful_solve() -> None:
    prof = Profile(dt_s=0.2, v_mps=[10.0, 10.0, 10.0], a_mps2=[0.0, 0.0, 0.0])
    for reason in (Reason.SOLVER_FAILED, Reason.DEADLINE):
        adv = advice_from_advisory(advisory(mode="nmpc", profile=prof, reason=reason.value), 1.0)
        assert adv is not None and isinstance(adv.detail, NmpcResult)
        assert not adv.detail.success


def test_vehicle_halves() -> None:
    assert vehicle_half("mtla") is AdviceFollower
    assert vehicle_half("nmpc") is NmpcFollower
    with pytest.raises(ValueError, match="baseline"):
        vehicle_half("baseline")


class Silent:
    """An edge that never answers."""

    def __init__(self) -> None:
        self.stats = EdgeStats()

    def exchange(
        self, t_s: float, arrivals: Sequence[tuple[float, VehicleMessage]]
    ) -> list[tuple[float, Advice]]:
        return []

    def close(self) -> None:
        pass


def test_a_remote_driver_only_drives(make_one_light: ScenarioFactory) -> None:
    driver = RemoteDriver("mtla")
    assert driver.advised and driver.name == "mtla"
    with pytest.raises(RuntimeError, match="reset"):
        driver.command(Observation(0.0, 0.0, 10.0, 0.0, 0.9, None))
    with pytest.raises(RuntimeError, match="advisory service"):
        driver.advise(None)  # type: ignore[arg-type]  # never called by the runner
    # Without any advice it drives like driver 1 (the follower's fallback), so a run with an
    # edge that never answers still reaches the end safely.
    scen = make_one_light([("green", 30.0), ("red", 30.0)], duration_s=60.0)

    run = run_vehicle(
        scen, driver, scen.vehicles[0], RunConfig(), edge_factory=lambda d, v, g: Silent()
    )
    assert run.reached_end and not [c for c in run.crossings if c.colour != "green"]
    assert run.advices_delivered == 0
