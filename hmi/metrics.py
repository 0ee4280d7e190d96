"""Prometheus metrics of the HMI (`/metrics`), read from the hub when scraped.

- `tla_hmi_messages_received_total{key}`: messages received per key pattern (accepted + rejected);
- `tla_hmi_messages_rejected_total{key,reason}`: dropped messages per key pattern and reason;
- `tla_hmi_websocket_clients{page}`: open WebSockets per page kind (`site`, `vehicle`);
- `tla_hmi_vehicles`, `tla_hmi_signals{state}` (`fresh`/`stale`), `tla_hmi_roads`.

"key" is the key pattern's name (`vehicle-gps`, `map-signal`, ...), not the concrete key, so
the number of series stays bounded however many vehicles come and go. Each app has its own
registry, so several HMIs in one process (tests, the demo) do not clash.
"""

from collections.abc import Iterator

from prometheus_client import CollectorRegistry
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, Metric
from prometheus_client.registry import Collector

from hmi.hub import Hub


class HubCollector(Collector):
    """Yields the metrics above from one hub (called on the app's loop when scraped)."""

    def __init__(self, hub: Hub) -> None:
        self.hub = hub

    def collect(self) -> Iterator[Metric]:
        snap = self.hub.counters.snapshot()
        received = CounterMetricFamily(
            "tla_hmi_messages_received", "Messages received per key pattern.", labels=["key"]
        )
        rejected = CounterMetricFamily(
            "tla_hmi_messages_rejected",
            "Messages dropped per key pattern and reason.",
            labels=["key", "reason"],
        )
        for key in sorted(set(snap.accepted) | set(snap.rejected)):
            by_reason = snap.rejected.get(key, {})
            received.add_metric([key], snap.accepted.get(key, 0) + sum(by_reason.values()))
            for reason, n in sorted(by_reason.items()):
                rejected.add_metric([key, reason], n)
        yield received
        yield rejected
        clients = GaugeMetricFamily(
            "tla_hmi_websocket_clients", "Open WebSockets per page kind.", labels=["page"]
        )
        for page in ("site", "vehicle"):
            clients.add_metric([page], self.hub.clients[page])
        yield clients
        state = self.hub.state
        yield GaugeMetricFamily(
            "tla_hmi_vehicles", "Vehicles tracked.", value=len(state.vehicle_ids)
        )
        health = state.health_view(self.hub.clock())
        signals = GaugeMetricFamily("tla_hmi_signals", "Signals by freshness.", labels=["state"])
        signals.add_metric(["fresh"], len(health.signals_fresh))
        signals.add_metric(["stale"], len(health.signals_stale))
        yield signals
        yield GaugeMetricFamily("tla_hmi_roads", "Roads known.", value=len(state.roads))


def registry_for(hub: Hub) -> CollectorRegistry:
    """A fresh registry holding only this hub's metrics."""
    registry = CollectorRegistry(auto_describe=False)
    registry.register(HubCollector(hub))
    return registry
