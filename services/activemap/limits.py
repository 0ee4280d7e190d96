"""Dynamic speed limits over the static ones (paper, Table INP_TL: "Road Limit Speed:
Static/Dynamic"; KEYSPACE.md `SpeedLimitUpdate` -> `Road.speed_limit`).

The newest `SpeedLimitUpdate` of a road replaces the previous one; an empty zone list clears
them. Where zones are in force, the limit is the lowest of the static limit and every zone
covering the point. A zone is in force until its `until` (exclusive; judged on the site clock
of message times; before any message time is known every zone counts as in force).

An update is refused when its road is unknown (`unknown-road`), a zone reaches past the road
end (`outside-road`), or it is older than the road's current update (`older-than-current`;
the same timestamp: `duplicate`).
"""

import itertools
from collections.abc import Iterable

from services.common.rejects import MessageError
from services.contract import Road, SpeedLimitSegment, SpeedLimitUpdate, SpeedLimitZone

_EPS_M = 1e-6


def apply_zones(
    static: list[SpeedLimitSegment], zones: Iterable[SpeedLimitZone], length_m: float
) -> list[SpeedLimitSegment]:
    """Segments of min(static, zones) over [0, length_m], equal neighbours merged."""
    zones = [z for z in zones if z.from_m < length_m]
    cuts = {0.0, length_m}
    cuts.update(s.from_m for s in static)
    cuts.update(s.to_m for s in static)
    for z in zones:
        cuts.update((z.from_m, min(z.to_m, length_m)))
    points: list[float] = []
    for c in sorted(c for c in cuts if 0.0 <= c <= length_m):
        if points and c - points[-1] <= _EPS_M:  # cuts closer than 1 µm are one cut
            if c == length_m:
                points[-1] = length_m
            continue
        points.append(c)
    out: list[SpeedLimitSegment] = []
    for a, b in itertools.pairwise(points):
        mid = 0.5 * (a + b)
        limits = [s.limit_mps for s in static if s.from_m <= mid < s.to_m]
        limits += [z.limit_mps for z in zones if z.from_m <= mid < z.to_m]
        if not limits:  # a gap in the static limits: the nearest static segment's
            limits = [
                min(static, key=lambda s: min(abs(s.from_m - mid), abs(s.to_m - mid))).limit_mps
            ]
        limit = min(limits)
        if out and out[-1].limit_mps == limit and abs(out[-1].to_m - a) <= _EPS_M:
            out[-1] = SpeedLimitSegment(from_m=out[-1].from_m, to_m=b, limit_mps=limit)
        else:
            out.append(SpeedLimitSegment(from_m=a, to_m=b, limit_mps=limit))
    return out


class SpeedLimits:
    """Static roads with the dynamic zones currently received."""

    def __init__(self, roads: Iterable[Road]) -> None:
        self.static = {r.road_id: r for r in roads}
        self._updates: dict[str, SpeedLimitUpdate] = {}

    def validate(self, update: SpeedLimitUpdate) -> None:
        """Raise `MessageError` if `update` cannot replace its road's current zones."""
        road = self.static.get(update.road_id)
        if road is None:
            raise MessageError("unknown-road", f"road {update.road_id!r} is not in the map")
        for k, zone in enumerate(update.zones):
            if zone.to_m > road.length_m + _EPS_M:
                raise MessageError(
                    "outside-road",
                    f"{update.road_id}: zones[{k}] ends at {zone.to_m} m, past the road end "
                    f"{road.length_m} m",
                )
        current = self._updates.get(update.road_id)
        if current is not None:
            if update.timestamp < current.timestamp:
                raise MessageError(
                    "older-than-current",
                    f"{update.road_id}: timestamp {update.timestamp} is older than "
                    f"{current.timestamp}",
                )
            if update.timestamp == current.timestamp:
                raise MessageError("duplicate", f"{update.road_id}: timestamp already held")

    def apply(self, update: SpeedLimitUpdate) -> None:
        """Validate and apply `update`; raise `MessageError` if refused."""
        self.validate(update)
        self._updates[update.road_id] = update

    def restore(self, update: SpeedLimitUpdate) -> None:
        """Put back a persisted update (no age check); ignored for an unknown road."""
        if update.road_id in self.static:
            self._updates[update.road_id] = update

    def current(self, road_id: str) -> SpeedLimitUpdate | None:
        """The road's current update, if any."""
        return self._updates.get(road_id)

    def road(self, road_id: str, now: float | None) -> Road:
        """The road with the zones in force at `now` (s) applied to its speed limits."""
        road = self.static[road_id]
        update = self._updates.get(road_id)
        if update is None:
            return road
        zones = [z for z in update.zones if z.until is None or now is None or z.until > now]
        if not zones:
            return road
        limits = apply_zones(road.speed_limit, zones, road.length_m)
        return road.model_copy(update={"speed_limit": limits})

    def roads(self, now: float | None) -> dict[str, Road]:
        """Every road, by id."""
        return {rid: self.road(rid, now) for rid in self.static}
