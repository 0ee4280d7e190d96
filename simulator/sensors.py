"""On-board sensors of a simulated vehicle: GPS, CAN and smart tyres, each at its own rate.

- GPS: the front's position from `RoadGeometry` (lat, lon, heading), with optional Gaussian
  noise: `gps_noise_m` (σ per horizontal axis, m) and `gps_heading_noise_deg`.
- CAN: speed (optional noise σ `can_speed_noise_mps`, clipped at 0), acceleration, and the
  motor torque and speed (P = T·ω, from `EnergyModel.motor_torque_speed`).
- Smart tyres: μ of the road under the vehicle with Gaussian noise σ `tyre_mu_noise`, clipped to
  [0, MU_MAX], confidence 1 without noise, else 1 - min(σ / 0.2, 0.5).

Rates are quantized to the control step: a sensor at `hz` fires every max(1, round(1/(hz·dt)))
steps, starting at the vehicle's first step. Noise comes from the seeded generator given.

Positions: an exact ENU -> WGS84 conversion (`services.geometry.road.geodetic_from_enu`) costs
about 0.4 ms, more than the rest of a step. `GeoTable` therefore converts, once per run and
vectorized (the same fixed-point inverse), the road's centre line every `GEO_TABLE_STEP_M`
together with the local Jacobian d(lat, lon)/d(east, north); a position is its nearest table
point plus the Jacobian times the offset (one-metre forward differences). The error is under
0.2 mm within 25 m of the centre line; a test checks it against the exact conversion.
"""

import math
from dataclasses import dataclass

import numpy as np
import pymap3d

from services.contract.models import MU_MAX, CanSample, GpsSample, LatLon, TyreSample
from services.geometry.road import RoadGeometry
from simulator.energy import EnergyModel

GEO_TABLE_STEP_M = 2.0
"""Spacing of the precomputed centre-line positions, m."""


def _geodetic(east: np.ndarray, north: np.ndarray, origin: LatLon) -> tuple[np.ndarray, np.ndarray]:
    """Vectorized exact inverse of ENU (height 0), as `geodetic_from_enu` does it."""
    up = np.zeros_like(east)
    lat, lon, h = pymap3d.enu2geodetic(east, north, up, origin.lat, origin.lon, 0.0)
    for _ in range(3):
        up = up - np.asarray(h)
        lat, lon, h = pymap3d.enu2geodetic(east, north, up, origin.lat, origin.lon, 0.0)
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)


class GeoTable:
    """WGS84 positions near a road's centre line (see the module docstring)."""

    def __init__(self, geometry: RoadGeometry, step_m: float = GEO_TABLE_STEP_M) -> None:
        self.geometry = geometry
        self.step_m = step_m
        n = max(2, math.ceil(geometry.length_m / step_m) + 1)
        s = np.minimum(np.arange(n, dtype=float) * step_m, geometry.length_m)
        self.east = np.interp(s, geometry.s_at_vertex, geometry.east)
        self.north = np.interp(s, geometry.s_at_vertex, geometry.north)
        self.lat, self.lon = _geodetic(self.east, self.north, geometry.origin)
        lat_e, lon_e = _geodetic(self.east + 1.0, self.north, geometry.origin)
        lat_n, lon_n = _geodetic(self.east, self.north + 1.0, geometry.origin)
        self.dlat_de, self.dlon_de = lat_e - self.lat, lon_e - self.lon
        self.dlat_dn, self.dlon_dn = lat_n - self.lat, lon_n - self.lon

    def latlon(self, s_m: float, east: float, north: float) -> tuple[float, float]:
        """Latitude and longitude (deg) of the ENU point (`east`, `north`) near abscissa `s_m`."""
        k = min(max(round(s_m / self.step_m), 0), len(self.east) - 1)
        de = east - float(self.east[k])
        dn = north - float(self.north[k])
        lat = float(self.lat[k]) + de * float(self.dlat_de[k]) + dn * float(self.dlat_dn[k])
        lon = float(self.lon[k]) + de * float(self.dlon_de[k]) + dn * float(self.dlon_dn[k])
        return lat, lon


@dataclass(frozen=True)
class SensorConfig:
    """Rates (Hz) and noise (σ, in the unit named) of the on-board sensors."""

    gps_hz: float = 10.0
    gps_noise_m: float = 0.0
    gps_heading_noise_deg: float = 0.0
    can_hz: float = 10.0
    can_speed_noise_mps: float = 0.0
    tyre_hz: float = 1.0
    tyre_mu_noise: float = 0.02

    def __post_init__(self) -> None:
        for name in ("gps_hz", "can_hz", "tyre_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be > 0 Hz, got {value}")
        for name in (
            "gps_noise_m",
            "gps_heading_noise_deg",
            "can_speed_noise_mps",
            "tyre_mu_noise",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be >= 0, got {value}")


def period_steps(hz: float, dt_s: float) -> int:
    """Steps between two samples of a sensor at `hz` with control step `dt_s`."""
    return max(1, round(1.0 / (hz * dt_s)))


@dataclass(frozen=True)
class SensorBatch:
    """What the sensors produced at one step (None: that sensor did not fire)."""

    t_s: float
    gps: GpsSample | None
    can: CanSample | None
    tyre: TyreSample | None


class Sensors:
    """The sensors of one vehicle."""

    def __init__(
        self,
        config: SensorConfig,
        vehicle_id: str,
        *,
        geometry: RoadGeometry,
        energy: EnergyModel,
        dt_s: float,
        rng: np.random.Generator,
    ) -> None:
        self.config = config
        self.vehicle_id = vehicle_id
        self.geometry = geometry
        self.energy = energy
        self._rng = rng
        self.geo = GeoTable(geometry)
        self._gps_every = period_steps(config.gps_hz, dt_s)
        self._can_every = period_steps(config.can_hz, dt_s)
        self._tyre_every = period_steps(config.tyre_hz, dt_s)

    def sample(
        self,
        step: int,
        t_s: float,
        *,
        s_m: float,
        v_mps: float,
        a_mps2: float,
        force_n: float,
        mu: float,
    ) -> SensorBatch:
        """Samples at step index `step` (time `t_s`) for the true state given."""
        cfg = self.config
        gps = can = tyre = None
        east, north, heading = self.geometry.enu_at(s_m)
        if step % self._can_every == 0:
            v = v_mps
            if cfg.can_speed_noise_mps > 0.0:
                v = max(0.0, v + float(self._rng.normal(0.0, cfg.can_speed_noise_mps)))
            torque, omega = self.energy.motor_torque_speed(force_n, v_mps)
            can = CanSample(
                vehicle_id=self.vehicle_id,
                timestamp=t_s,
                speed_mps=v,
                accel_mps2=a_mps2,
                motor_torque_nm=torque,
                motor_speed_radps=omega,
            )
        if step % self._tyre_every == 0:
            lat, lon = self.geo.latlon(s_m, east, north)
            mu_est = mu
            confidence = 1.0
            if cfg.tyre_mu_noise > 0.0:
                mu_est = mu + float(self._rng.normal(0.0, cfg.tyre_mu_noise))
                confidence = 1.0 - min(cfg.tyre_mu_noise / 0.2, 0.5)
            tyre = TyreSample(
                vehicle_id=self.vehicle_id,
                timestamp=t_s,
                lat=lat,
                lon=lon,
                mu=min(max(mu_est, 0.0), MU_MAX),
                confidence=confidence,
            )
        if step % self._gps_every == 0:
            if cfg.gps_noise_m > 0.0:
                east += float(self._rng.normal(0.0, cfg.gps_noise_m))
                north += float(self._rng.normal(0.0, cfg.gps_noise_m))
            if cfg.gps_heading_noise_deg > 0.0:
                heading += float(self._rng.normal(0.0, cfg.gps_heading_noise_deg))
            heading %= 360.0
            if heading >= 360.0:
                heading = 0.0
            lat, lon = self.geo.latlon(s_m, east, north)
            gps = GpsSample(
                vehicle_id=self.vehicle_id,
                timestamp=t_s,
                lat=lat,
                lon=lon,
                heading_deg=heading,
                speed_mps=v_mps,
            )
        return SensorBatch(t_s, gps, can, tyre)
