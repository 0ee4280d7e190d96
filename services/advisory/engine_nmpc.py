"""Mode `nmpc` of the advisory service: the optimal MTLA on top of each MTLA decision.

One `NmpcAdvisor` (one built CasADi solver) per process, shared by every vehicle; each vehicle's
`NmpcOptimizer` holds only its id, so the advisor keeps its warm start. Choices:
- the vehicle model is the documented default `VehicleModel` (the edge does not know each car's;
  a per-vehicle model would come with the vehicle's registration, not in the key space v1);
- μ for the horizon is the lowest on the stretch reachable within it at the highest speed limit,
  from the active map's friction profile;
- the solver's buffers are not thread-safe, so with several worker threads the solves of one
  process take turns on a lock (the GIL serialises most of the work anyway; more throughput
  comes from more processes: `--shard`).
"""

import threading
import time
from collections.abc import Callable

from services.advisory.corridor import Corridor
from services.advisory.engine import Optimizer
from services.advisory.mtla import MtlaResult
from services.advisory.nmpc import NmpcAdvisor
from services.contract import Advisory


class NmpcOptimizer:
    """The NMPC for one vehicle, sharing the process's solver."""

    def __init__(self, vehicle_id: str, advisor: NmpcAdvisor, lock: threading.Lock) -> None:
        self.vehicle_id = vehicle_id
        self.advisor = advisor
        self.lock = lock

    def advise(
        self, result: MtlaResult, a_mps2: float, corridor: Corridor, started: float
    ) -> Advisory:
        """The optimal profile's Advisory for this MTLA result (mode `nmpc`)."""
        p = self.advisor.params
        v_top = max(seg.limit_mps for seg in corridor.road.speed_limit)
        reach = result.s_m + max(v_top, result.v_mps) * p.horizon_s
        mu = corridor.mu.min_over(result.s_m, min(reach, corridor.road.length_m))
        with self.lock:
            nmpc = self.advisor.advise(
                self.vehicle_id,
                mtla=result,
                signals=corridor.signals,
                s_m=result.s_m,
                v_mps=result.v_mps,
                a_mps2=a_mps2,
                t_s=result.t_s,
                mu=mu,
            )
        return nmpc.to_advisory(
            self.vehicle_id,
            result.t_s,
            (time.perf_counter() - started) * 1e3,
            road_id=corridor.road.road_id,
        )

    def forget(self) -> None:
        """Drop this vehicle's warm start."""
        with self.lock:
            self.advisor.forget(self.vehicle_id)


def nmpc_optimizer_factory() -> Callable[[str], Optimizer]:
    """Build the solver once and return a per-vehicle optimizer factory."""
    advisor = NmpcAdvisor()
    lock = threading.Lock()

    def make(vehicle_id: str) -> Optimizer:
        return NmpcOptimizer(vehicle_id, advisor, lock)

    return make
