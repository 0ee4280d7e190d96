"""Road friction of a scenario as a piecewise-constant function of the abscissa.

The scenario's spans (a later span overrides an earlier one, `DEFAULT_MU` where none applies)
are flattened once into sorted breakpoints, so `mu_at` is a bisection and `min_between` a short
scan. `to_profile` gives the contract's `FrictionProfile` (what the active map would publish).
"""

import bisect
import math

from services.contract.models import FrictionCell, FrictionProfile
from services.contract.scenario import DEFAULT_MU, Scenario


class FrictionMap:
    """μ along the road: value `mus[k]` over [`starts[k]`, `starts[k+1]`)."""

    def __init__(self, scenario: Scenario) -> None:
        self.road_id = scenario.road.id
        self.length_m = scenario.road.length_m
        cuts = sorted({0.0, *(p for sp in scenario.friction for p in (sp.from_m, sp.to_m))})
        cuts = [c for c in cuts if c < self.length_m]
        self.starts = cuts
        self.mus = [scenario.mu_at(c) for c in cuts]
        self.default_mu = DEFAULT_MU

    def mu_at(self, s_m: float) -> float:
        """μ at abscissa `s_m` (the first piece before 0, the last beyond the end)."""
        k = bisect.bisect_right(self.starts, s_m) - 1
        return self.mus[max(k, 0)]

    def min_between(self, s0_m: float, s1_m: float) -> float:
        """Lowest μ over [s0_m, s1_m]."""
        lo, hi = min(s0_m, s1_m), max(s0_m, s1_m)
        k0 = max(bisect.bisect_right(self.starts, lo) - 1, 0)
        k1 = max(bisect.bisect_right(self.starts, hi) - 1, 0)
        return min(self.mus[k0 : k1 + 1])

    def to_profile(self, cell_m: float = 5.0, updated_at: float = 0.0) -> FrictionProfile:
        """The friction as a `FrictionProfile` of `cell_m` cells; a cell takes the lowest μ
        found in it (conservative), and only cells that differ from `DEFAULT_MU` are listed."""
        cells: list[FrictionCell] = []
        n = math.ceil(self.length_m / cell_m)
        for k in range(n):
            a = k * cell_m
            b = min(a + cell_m, self.length_m)
            mu = self.min_between(a, math.nextafter(b, -math.inf))
            if mu != self.default_mu:
                cells.append(FrictionCell(from_m=a, mu=mu, confidence=1.0, updated_at=updated_at))
        return FrictionProfile(
            road_id=self.road_id, cell_m=cell_m, cells=cells, default_mu=self.default_mu
        )
