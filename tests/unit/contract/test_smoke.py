"""First smoke test of the contract: a key round-trips and a bad id is refused."""

import pytest

from services.contract import InvalidIdError, keys


def test_gps_key_round_trip() -> None:
    key = keys.VEHICLE_GPS.key(site="demo", vehicle="ego")
    assert key == "tla/demo/vehicle/ego/gps"
    assert keys.VEHICLE_GPS.parse(key) == {"site": "demo", "vehicle": "ego"}


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "a$", "a#", "a?", "a@", "a b", "a\tb"])
def test_bad_ids_raise(bad: str) -> None:
    with pytest.raises(InvalidIdError):
        keys.VEHICLE_GPS.key(site="demo", vehicle=bad)
