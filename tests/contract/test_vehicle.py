"""Vehicle keys: `vehicle/{v}/can` and `vehicle/{v}/gps` from a vehicle, with its token
`alive/vehicle/{v}`, yield one schema-valid `vehicle/{v}/advisory` per fix, answering it."""

import time

import zenoh

from services.contract import Advisory, Road, SignalState, keys

from .checks import can, fix, put, schema_valid
from .live import Received, Target, Watch

SiteMap = tuple[Road, dict[str, SignalState]]


def test_gps_and_can_yield_one_schema_valid_advisory_per_fix(
    target: Target,
    vehicle: zenoh.Session,
    operator: zenoh.Session,
    site_map: SiteMap,
    clock_offset: float,
) -> None:
    road, _ = site_map
    v = target.vehicle
    token = vehicle.liveliness().declare_token(keys.ALIVE_VEHICLE.key(site=target.site, vehicle=v))
    advice = Watch(vehicle, keys.VEHICLE_ADVISORY.key(site=target.site, vehicle=v))
    try:
        tokens = operator.liveliness().get(keys.ALIVE_VEHICLE.key(site=target.site, vehicle=v))
        assert [str(r.ok.key_expr) for r in tokens if r.ok is not None] == [
            keys.ALIVE_VEHICLE.key(site=target.site, vehicle=v)
        ]
        answered: list[Advisory] = []
        for i, s_m in enumerate((200.0, 201.0, 202.0)):
            t = time.time() + clock_offset
            put(vehicle, keys.VEHICLE_CAN.key(site=target.site, vehicle=v), can(v, t - 0.05))
            put(vehicle, keys.VEHICLE_GPS.key(site=target.site, vehicle=v), fix(road, v, s_m, t))

            def answers(r: Received, t: float = t) -> bool:
                return bool(r.json().get("sample_timestamp") == t)

            item = advice.next(answers, what=f"advice for fix {i}")
            answered.append(Advisory.model_validate(schema_valid("Advisory", item)))
    finally:
        advice.close()
        token.undeclare()
    for a in answered:
        assert a.vehicle_id == v
        assert a.road_id == road.road_id, f"fix on the road got reason {a.reason}"
        assert a.reason != "off-road"
        assert a.s_m is not None and 0.0 <= a.s_m <= road.length_m
    # the service filters the abscissa with CAN odometry and never moves it backwards
    assert [a.s_m for a in answered] == sorted(a.s_m or 0.0 for a in answered)
