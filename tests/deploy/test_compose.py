"""deploy/compose.yaml (and its TLS override): valid against the Compose Specification schema,
and every command, variable, file and health check it uses is one the services accept."""

import importlib.metadata
import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import zenoh
from check_jsonschema.builtin_schemas import get_builtin_schema

from services.common.zenoh_setup import ZenohSettings

from .spec import (
    DEPLOY,
    REPO,
    TLA_IMAGE_SCENARIOS,
    command_env,
    interpolate,
    load_yaml_docs,
    option_value,
    parse_tla,
    shard_set,
)

COMPOSE = DEPLOY / "compose.yaml"
COMPOSE_TLS = DEPLOY / "compose.tls.yaml"
TLS_ENV = DEPLOY / "tls.env"
TLA_SERVICES = {"activemap", "advisory-0", "advisory-1", "hmi", "simulator"}


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    (doc,) = load_yaml_docs(COMPOSE)
    return doc


def tls_env() -> dict[str, str]:
    pairs = [ln.split("=", 1) for ln in TLS_ENV.read_text().splitlines() if "=" in ln]
    return {k.strip(): v.strip() for k, v in pairs if not k.lstrip().startswith("#")}


def host_path(service: dict[str, Any], container_path: str, env: dict[str, str]) -> Path:
    """The repository file a bind mount of `service` puts at `container_path`."""
    for mount in service.get("volumes", []):
        source, target, *_ = interpolate(mount, env).split(":")
        if target == container_path:
            return (COMPOSE.parent / source).resolve()
        if container_path.startswith(target + "/"):
            return (COMPOSE.parent / source / container_path[len(target) + 1 :]).resolve()
    raise AssertionError(f"nothing is mounted at {container_path}")


@pytest.mark.parametrize("path", [COMPOSE, COMPOSE_TLS], ids=lambda p: p.name)
def test_compose_files_are_valid_compose_spec(path: Path) -> None:
    schema = get_builtin_schema("vendor.compose-spec")
    for doc in load_yaml_docs(path):
        errors = list(jsonschema.Draft7Validator(schema).iter_errors(doc))
        assert not errors, "; ".join(f"{list(e.path)}: {e.message}" for e in errors[:5])


def test_router_is_zenohd_of_the_python_packages_version(compose: dict[str, Any]) -> None:
    router = compose["services"]["router"]
    version = importlib.metadata.version("eclipse-zenoh")
    assert router["image"] == f"eclipse/zenoh:{version}"
    assert router["command"] == ["-c", "/etc/zenoh/router.json5"]
    config = host_path(router, "/etc/zenoh/router.json5", {})
    assert config == (REPO / "deploy/zenoh/router.json5").resolve()
    conf = zenoh.Config.from_file(str(config))  # the same config types as zenohd 1.10.2
    assert json.loads(conf.get_json("access_control/enabled")) is True
    dictionary = json.loads(conf.get_json("transport/auth/usrpwd/dictionary_file"))
    assert host_path(router, dictionary, {}).is_file()
    assert "7447:7447/tcp" in router["ports"]


@pytest.mark.parametrize("name", sorted(TLA_SERVICES))
def test_service_command_and_environment_are_accepted(compose: dict[str, Any], name: str) -> None:
    service = compose["services"][name]
    assert service["image"].startswith("${TLA_IMAGE:-tla-edge")
    assert service["build"] == {"context": "..", "dockerfile": "Dockerfile"}
    args = [interpolate(str(a)) for a in service["command"]]
    env = {k: interpolate(str(v)) for k, v in service["environment"].items()}
    parse_tla(args, env)  # raises click.UsageError/BadParameter on anything it would refuse
    accepted = command_env(args[0]) | command_env("health")
    assert set(env) <= accepted, f"not read by tla {args[0]}: {set(env) - accepted}"
    assert (env["TLA_MODE"], env["TLA_CONNECT"], env["TLA_MULTICAST"]) == (
        "client",
        "tcp/router:7447",
        "false",
    )
    client_file = host_path(service, env["TLA_ZENOH_CONFIG"], {})
    role = "advisory" if name.startswith("advisory") else name
    assert client_file.name == f"client-{role}.json5"
    settings = ZenohSettings.model_validate(
        {k[4:].lower(): v for k, v in env.items() if k != "TLA_LOG_LEVEL"}
        | {"zenoh_config": client_file}
    )
    conf = zenoh.Config.from_file(str(settings.zenoh_config))
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("transport/auth/usrpwd/user")) == role


@pytest.mark.parametrize("name", sorted(TLA_SERVICES | {"router"}))
def test_every_service_has_a_health_check_and_waits_for_healthy_dependencies(
    compose: dict[str, Any], name: str
) -> None:
    services = compose["services"]
    service = services[name]
    test = service["healthcheck"]["test"]
    assert test[0] in {"CMD", "CMD-SHELL"}
    if test[1] == "tla":
        ctx = parse_tla([interpolate(str(a)) for a in test[2:]])
        assert ctx.info_name == "health"
        role = "advisory" if name.startswith("advisory") else name
        assert ctx.params["service"] == role
        instance = option_value([interpolate(str(a)) for a in service["command"]], "--instance")
        assert ctx.params["instance"] == instance, "the probe asks for another instance"
    for dep, cond in service.get("depends_on", {}).items():
        assert cond == {"condition": "service_healthy"}, f"{name} -> {dep}: {cond}"
        assert "healthcheck" in services[dep]
    if name != "router":
        assert "router" in service["depends_on"]


def test_start_up_order_has_no_cycle_and_profiles_are_right(compose: dict[str, Any]) -> None:
    services = compose["services"]
    order: list[str] = []
    pending = dict(services)
    while pending:
        ready = [n for n, s in pending.items() if set(s.get("depends_on", {})) <= set(order)]
        assert ready, f"dependency cycle among {sorted(pending)}"
        order.extend(sorted(ready))
        for n in ready:
            del pending[n]
    assert order[0] == "router" and order[1] == "activemap"
    assert services["simulator"]["profiles"] == ["demo"]
    assert all("profiles" not in s for n, s in services.items() if n != "simulator")


def test_advisory_replicas_cover_every_shard_once(compose: dict[str, Any]) -> None:
    shards = [
        option_value([interpolate(str(a)) for a in s["command"]], "--shard")
        for n, s in compose["services"].items()
        if n.startswith("advisory")
    ]
    n, ks = shard_set(shards)
    assert len(shards) == n and ks == set(range(n))


def test_active_map_keeps_its_database_on_a_volume_and_serves_the_paper_road(
    compose: dict[str, Any],
) -> None:
    service = compose["services"]["activemap"]
    args = [interpolate(str(a)) for a in service["command"]]
    assert option_value(args, "--db").startswith("/var/lib/tla/")
    assert "activemap-data:/var/lib/tla" in service["volumes"]
    assert "activemap-data" in compose["volumes"]
    scenario = option_value(args, "--map")
    assert scenario == f"{TLA_IMAGE_SCENARIOS}/paper-corridor-4tl.json"
    assert (REPO / "scenarios" / Path(scenario).name).is_file()


def test_hmi_is_published_on_port_8000(compose: dict[str, Any]) -> None:
    hmi = compose["services"]["hmi"]
    assert interpolate(hmi["ports"][0]) == "8000:8000"
    assert option_value(hmi["command"], "--http") == "0.0.0.0:8000"


def test_tls_profile_mounts_each_role_only_its_own_certificate(compose: dict[str, Any]) -> None:
    (override,) = load_yaml_docs(COMPOSE_TLS)
    env = tls_env()
    assert env["TLA_ROUTER_CONFIG"] == "router-tls.json5"
    assert env["TLA_ROUTER_ENDPOINT"].startswith("tls/router:")
    for name, service in override["services"].items():
        assert name in compose["services"], f"{name} is not a service of compose.yaml"
        targets = {interpolate(v, env).split(":")[1] for v in service["volumes"]}
        role = "router" if name == "router" else name.split("-")[0]
        base = "/etc/zenoh/tls" if name == "router" else "/etc/tla/tls"
        assert targets == {f"{base}/ca.pem", f"{base}/{role}.pem", f"{base}/{role}.key"}
    routed = {interpolate(v, env) for v in compose["services"]["router"]["volumes"]}
    assert "/srv/tla/zenoh/router-tls.json5:/etc/zenoh/router.json5:ro" in routed
