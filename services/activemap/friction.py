"""Tyre-road friction per road cell from smart-tyre reports (paper, Table INP_TL: "Road
friction coefficient", estimated by smart tyres and held in the active map).

A report (lat, lon, μ_i, confidence c_i, time t_i) is map-matched to a road and abscissa s
(`services.geometry.MapMatcher`, position only: a tyre report has no heading) and lands in cell
k = floor(s / cell_m); reports off every road are refused (`off-road`).

Estimator (the paper is silent; chosen here): an exponentially decayed, confidence-weighted
mean with half-life τ, shrunk towards a prior μ_0 (the scenario friction at the cell centre,
`DEFAULT_MU` where the scenario has none) held with weight w_0 (in units of one fully
confident report). With decay d(Δt) = 2^(-Δt/τ), at time T:

    W(T) = Σ_i c_i · d(T - t_i)                      (decayed total weight)
    μ̂(T) = (w_0·μ_0 + Σ_i c_i · d(T - t_i) · μ_i) / (w_0 + W(T))
    confidence(T) = W(T) / (w_0 + W(T))              (0: prior only, -> 1 with many reports)

So fresh, confident reports dominate, old ones fade back to the prior, and the result does
not depend on the order reports arrive in. A cell keeps only (W, M = Σ c_i d μ_i, t_ref) at its
newest report time t_ref, which is also what `store` persists. Times are message times.

Published profile: cells with confidence >= `min_confidence` at their estimate; cells whose
prior differs from the profile's `default_mu` (the most common prior, ties to the lowest μ)
at their prior with confidence 0 and `updated_at` 0 (known only from the static map).
"""

import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from services.common.rejects import MessageError
from services.contract import FrictionCell, FrictionProfile, Road, TyreSample
from services.contract.models import MU_MAX
from services.geometry import MapMatcher, RoadGeometry

DEFAULT_CELL_M = 10.0
DEFAULT_HALF_LIFE_S = 600.0
"""Half-life τ of a report's weight, s (weather changes friction within tens of minutes)."""
DEFAULT_PRIOR_WEIGHT = 1.0
DEFAULT_MIN_CONFIDENCE = 0.01


@dataclass(frozen=True)
class CellStats:
    """Sufficient statistics of one cell at time `t_ref` (s): W and M of the module docstring."""

    weight: float
    weighted_mu: float
    t_ref: float


def decay(dt_s: float, half_life_s: float) -> float:
    """2^(-dt/τ): the factor a weight keeps after `dt_s` seconds."""
    return math.exp2(-dt_s / half_life_s)


def add_report(
    stats: CellStats | None, mu: float, confidence: float, t: float, half_life_s: float
) -> CellStats:
    """`stats` with one report (μ, c, t) added; a report older than `t_ref` is decayed to it."""
    if stats is None:
        return CellStats(confidence, confidence * mu, t)
    if t >= stats.t_ref:
        f = decay(t - stats.t_ref, half_life_s)
        return CellStats(stats.weight * f + confidence, stats.weighted_mu * f + confidence * mu, t)
    f = decay(stats.t_ref - t, half_life_s)
    return CellStats(
        stats.weight + confidence * f, stats.weighted_mu + confidence * mu * f, stats.t_ref
    )


def estimate(
    stats: CellStats | None,
    prior_mu: float,
    prior_weight: float,
    now: float | None,
    half_life_s: float,
) -> tuple[float, float]:
    """(μ̂, confidence) of a cell at `now` (no decay before `t_ref`, or if `now` is None)."""
    if stats is None:
        return prior_mu, 0.0
    f = decay(max(0.0, (now if now is not None else stats.t_ref) - stats.t_ref), half_life_s)
    w, m = stats.weight * f, stats.weighted_mu * f
    mu = (prior_weight * prior_mu + m) / (prior_weight + w)
    return min(max(mu, 0.0), MU_MAX), w / (prior_weight + w)


def n_cells(length_m: float, cell_m: float) -> int:
    """Cells covering a road of `length_m` (the last one may be shorter than `cell_m`)."""
    return max(1, math.ceil(length_m / cell_m - 1e-9))


def default_mu_of(priors: Sequence[float]) -> float:
    """The most common prior, ties to the lowest μ (the profile's `default_mu`)."""
    counts = Counter(priors)
    return min(counts, key=lambda mu: (-counts[mu], mu))


class FrictionMap:
    """Friction cells of every road."""

    def __init__(
        self,
        roads: Iterable[Road],
        priors: Mapping[str, Sequence[float]],
        *,
        cell_m: float = DEFAULT_CELL_M,
        half_life_s: float = DEFAULT_HALF_LIFE_S,
        prior_weight: float = DEFAULT_PRIOR_WEIGHT,
        min_confidence: float = DEFAULT_MIN_CONFIDENCE,
        matcher: MapMatcher | None = None,
    ) -> None:
        if cell_m <= 0 or half_life_s <= 0 or prior_weight <= 0:
            raise ValueError("cell_m, half_life_s and prior_weight must be > 0")
        self.roads = {r.road_id: r for r in roads}
        self.cell_m = cell_m
        self.half_life_s = half_life_s
        self.prior_weight = prior_weight
        self.min_confidence = min_confidence
        self.priors: dict[str, list[float]] = {}
        for road_id in self.roads:
            n = self.n_cells(road_id)
            prior = list(priors.get(road_id, ()))
            if len(prior) != n:
                raise ValueError(f"road {road_id}: {len(prior)} priors for {n} cells")
            self.priors[road_id] = prior
        self.matcher = matcher or MapMatcher(RoadGeometry.from_road(r) for r in self.roads.values())
        self._cells: dict[tuple[str, int], CellStats] = {}
        self._dirty: set[tuple[str, int]] = set()

    def n_cells(self, road_id: str) -> int:
        """Cells of a road (the last one may be shorter than `cell_m`)."""
        return n_cells(self.roads[road_id].length_m, self.cell_m)

    def cell_of(self, road_id: str, s_m: float) -> int:
        """The cell index holding abscissa `s_m` (clamped to the road)."""
        return min(max(int(s_m // self.cell_m), 0), self.n_cells(road_id) - 1)

    def add(self, sample: TyreSample) -> tuple[str, int]:
        """Add one report; return its (road id, cell). Raise `MessageError("off-road")`."""
        match = self.matcher.match(sample.lat, sample.lon)
        if match is None:
            raise MessageError(
                "off-road", f"tyre report at ({sample.lat:.6f}, {sample.lon:.6f}) is off the road"
            )
        cell = (match.road_id, self.cell_of(match.road_id, match.s_m))
        self._cells[cell] = add_report(
            self._cells.get(cell), sample.mu, sample.confidence, sample.timestamp, self.half_life_s
        )
        self._dirty.add(cell)
        return cell

    def profile(self, road_id: str, now: float | None) -> FrictionProfile:
        """The `FrictionProfile` of a road at `now` (s)."""
        priors = self.priors[road_id]
        default = default_mu_of(priors)
        cells: list[FrictionCell] = []
        for k, prior in enumerate(priors):
            stats = self._cells.get((road_id, k))
            mu, conf = estimate(stats, prior, self.prior_weight, now, self.half_life_s)
            if stats is not None and conf >= self.min_confidence:
                cells.append(
                    FrictionCell(
                        from_m=k * self.cell_m, mu=mu, confidence=conf, updated_at=stats.t_ref
                    )
                )
            elif prior != default:
                cells.append(
                    FrictionCell(from_m=k * self.cell_m, mu=prior, confidence=0.0, updated_at=0.0)
                )
        return FrictionProfile(road_id=road_id, cell_m=self.cell_m, cells=cells, default_mu=default)

    def stats(self, road_id: str, cell: int) -> CellStats | None:
        """The statistics of one cell, if it has reports."""
        return self._cells.get((road_id, cell))

    def load(self, road_id: str, cell: int, stats: CellStats) -> None:
        """Restore a cell (from the store); ignored if the road or cell does not exist."""
        if road_id in self.roads and 0 <= cell < self.n_cells(road_id):
            self._cells[(road_id, cell)] = stats

    def take_dirty(self) -> dict[tuple[str, int], CellStats]:
        """Cells changed since the last call, with their statistics (to persist)."""
        out = {c: self._cells[c] for c in self._dirty}
        self._dirty.clear()
        return out
