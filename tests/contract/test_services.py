"""Service keys: `alive/{service}/{instance}` tokens of the active map and the advisory
service, and their `stats/{service}/{instance}` counters, schema-valid."""

import zenoh

from services.contract import ServiceStats, keys

from .checks import get_all, schema_valid
from .live import Target, alive


def test_services_are_alive_and_answer_schema_valid_stats(
    target: Target, operator: zenoh.Session
) -> None:
    for service in ("activemap", "advisory"):
        tokens = alive(operator, target.site, service)
        assert tokens, f"no {service} liveliness token on tla/{target.site}/alive/{service}/*"
        assert all(keys.ALIVE_SERVICE.matches(k) for k in tokens)
    stats = [
        ServiceStats.model_validate(schema_valid("ServiceStats", item))
        for item in get_all(operator, keys.stats_all(target.site))
    ]
    services = {s.service for s in stats}
    assert {"activemap", "advisory"} <= services, services
    for s in stats:
        instance_token = keys.ALIVE_SERVICE.key(
            site=target.site, service=s.service, instance=s.instance
        )
        assert instance_token in alive(operator, target.site, s.service), f"{s.instance} not alive"
