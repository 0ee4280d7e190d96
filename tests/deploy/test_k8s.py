"""deploy/k8s: every manifest valid against the Kubernetes JSON schemas (strict), and the
commands, variables, probes, volumes and shard assignment the pods use are ones the services
accept and that fit together."""

from pathlib import Path
from typing import Any

import kubernetes_validate
import pytest
import yaml

from .spec import (
    K8S,
    REPO,
    TLA_IMAGE_SCENARIOS,
    command_env,
    expand_k8s,
    load_yaml_docs,
    option_value,
    parse_tla,
    shard_set,
)

K8S_VERSION = "1.30"
MANIFESTS = sorted(p for p in K8S.glob("*.yaml") if p.name != "kustomization.yaml")
SAMPLE_INDEX = "1"


def resources() -> list[dict[str, Any]]:
    return [doc for path in MANIFESTS for doc in load_yaml_docs(path)]


def workloads() -> dict[str, dict[str, Any]]:
    return {
        d["metadata"]["name"]: d
        for d in resources()
        if d["kind"] in {"Deployment", "StatefulSet"} and d["metadata"]["name"] != "tla-router"
    }


def container_env(workload: dict[str, Any]) -> dict[str, str]:
    """The container's environment with downward-API values as a pod would get them."""
    (container,) = workload["spec"]["template"]["spec"]["containers"]
    env: dict[str, str] = {}
    for item in container.get("env", []):
        if "value" in item:
            env[item["name"]] = str(item["value"])
            continue
        path = item["valueFrom"]["fieldRef"]["fieldPath"]
        if path == "metadata.name":
            env[item["name"]] = f"{workload['metadata']['name']}-{SAMPLE_INDEX}"
        elif path == "metadata.labels['apps.kubernetes.io/pod-index']":
            assert workload["kind"] == "StatefulSet", "pod-index exists on StatefulSet pods only"
            env[item["name"]] = SAMPLE_INDEX
        else:
            raise AssertionError(f"unexpected fieldRef {path}")
    return env


@pytest.mark.parametrize("doc", resources(), ids=lambda d: f"{d['kind']}/{d['metadata']['name']}")
def test_manifest_is_valid_kubernetes(doc: dict[str, Any]) -> None:
    kubernetes_validate.validate(doc, K8S_VERSION, strict=True)


def test_kustomization_lists_every_manifest_and_sets_the_namespace() -> None:
    kustomization = yaml.safe_load((K8S / "kustomization.yaml").read_text())
    assert kustomization["kind"] == "Kustomization"
    assert sorted(kustomization["resources"]) == [p.name for p in MANIFESTS]
    (namespace,) = [d for d in resources() if d["kind"] == "Namespace"]
    assert kustomization["namespace"] == namespace["metadata"]["name"] == "tla-edge"


@pytest.mark.parametrize("name", sorted(workloads()))
def test_container_args_env_and_probes_are_accepted(name: str) -> None:
    workload = workloads()[name]
    (container,) = workload["spec"]["template"]["spec"]["containers"]
    env = container_env(workload)
    args = [expand_k8s(str(a), env) for a in container["args"]]
    parse_tla(args, env)
    accepted = command_env(args[0]) | command_env("health")
    tla_vars = {k for k in env if k.startswith("TLA_")}
    assert tla_vars <= accepted, f"not read by tla {args[0]}: {tla_vars - accepted}"
    others = set(env) - tla_vars
    used = {k for k in others if any(f"$({k})" in str(a) for a in container["args"])}
    assert others == used, f"variables neither read by tla nor used in args: {others - used}"
    assert (env["TLA_MODE"], env["TLA_MULTICAST"]) == ("client", "false")
    assert env["TLA_CONNECT"] == "tls/tla-router:7447"
    mounts = {m["mountPath"]: m for m in container["volumeMounts"]}
    assert str(Path(env["TLA_ZENOH_CONFIG"]).parent) in mounts
    for probe in ("readinessProbe", "livenessProbe"):
        spec = container[probe]
        if "exec" in spec:
            ctx = parse_tla(spec["exec"]["command"][1:], env)
            assert ctx.info_name == "health"
            assert ctx.params["service"] == args[0]
            assert ctx.params["instance"] == option_value(args, "--instance")
        else:
            assert spec["httpGet"]["path"] == "/healthz"
    security = workload["spec"]["template"]["spec"]["securityContext"]
    assert security["runAsNonRoot"] is True and security["runAsUser"] == 10001


def test_advisory_statefulset_assigns_one_shard_per_pod() -> None:
    advisory = workloads()["tla-advisory"]
    replicas = advisory["spec"]["replicas"]
    shards = []
    for k in range(replicas):
        env = container_env(advisory) | {"SHARD_INDEX": str(k)}
        (container,) = advisory["spec"]["template"]["spec"]["containers"]
        args = [expand_k8s(str(a), env) for a in container["args"]]
        shards.append(option_value(args, "--shard"))
    n, ks = shard_set(shards)
    assert n == replicas and ks == set(range(replicas)), "replicas and SHARD_COUNT differ"


def test_active_map_database_is_on_its_volume_claim() -> None:
    activemap = workloads()["tla-activemap"]
    assert activemap["kind"] == "StatefulSet" and activemap["spec"]["replicas"] == 1
    (claim,) = activemap["spec"]["volumeClaimTemplates"]
    (container,) = activemap["spec"]["template"]["spec"]["containers"]
    mount = next(m for m in container["volumeMounts"] if m["name"] == claim["metadata"]["name"])
    args = [expand_k8s(str(a), container_env(activemap)) for a in container["args"]]
    assert option_value(args, "--db").startswith(mount["mountPath"] + "/")
    scenario = option_value(args, "--map")
    assert scenario.startswith(TLA_IMAGE_SCENARIOS + "/")
    assert (REPO / "scenarios" / Path(scenario).name).is_file()


def test_services_select_pods_and_ports_that_exist() -> None:
    pods = {
        d["metadata"]["name"]: d["spec"]["template"]
        for d in resources()
        if d["kind"] in {"Deployment", "StatefulSet"}
    }
    for svc in (d for d in resources() if d["kind"] == "Service"):
        matched = [
            t
            for t in pods.values()
            if svc["spec"]["selector"].items() <= t["metadata"]["labels"].items()
        ]
        assert matched, f"Service {svc['metadata']['name']} selects no pod"
        ports = {
            p["name"] for t in matched for c in t["spec"]["containers"] for p in c.get("ports", [])
        }
        for port in svc["spec"].get("ports", []):
            assert port["targetPort"] in ports, f"{svc['metadata']['name']}: {port}"


def test_router_mounts_the_generated_config_and_the_secrets_the_script_creates() -> None:
    router = next(d for d in resources() if d["metadata"]["name"] == "tla-router")
    (container,) = router["spec"]["template"]["spec"]["containers"]
    assert container["image"] == "eclipse/zenoh:1.10.2"
    volumes = {v["name"]: v for v in router["spec"]["template"]["spec"]["volumes"]}
    assert volumes["config"]["configMap"]["name"] == "tla-zenoh-router"
    script = (K8S / "make-secrets.sh").read_text()
    secrets = {
        v["secret"]["secretName"]
        for d in resources()
        if "template" in d.get("spec", {})
        for v in d["spec"]["template"]["spec"].get("volumes", [])
        if "secret" in v
    }
    for secret in secrets:
        role = secret.removeprefix("tla-zenoh-")
        assert secret in script or role in script.split("for role in ")[1].split(";")[0], secret
