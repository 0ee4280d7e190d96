"""What the deployment files may say: the commands, options and environment variables the
services really accept, read from the code (click commands, pydantic settings), not listed
by hand; and the small interpreters the tests need (compose `${VAR:-default}`, Kubernetes
`$(VAR)`)."""

import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import click
import yaml
from pydantic_settings import BaseSettings

from hmi.settings import HmiSettings
from services.cli import COMMANDS, cli
from services.common.zenoh_setup import ZenohSettings

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
ZENOH_DIR = DEPLOY / "zenoh"
K8S = DEPLOY / "k8s"
TLA_IMAGE_SCENARIOS = "/usr/share/tla/scenarios"


def load_yaml_docs(path: Path) -> list[dict[str, Any]]:
    """Every document of a YAML file (merge keys resolved)."""
    return [d for d in yaml.safe_load_all(path.read_text(encoding="utf-8")) if d is not None]


def settings_env(model: type[BaseSettings]) -> set[str]:
    """Environment variable names a pydantic-settings model reads (prefix + field, aliases)."""
    prefix = str(model.model_config.get("env_prefix", ""))
    names: set[str] = set()
    for name, info in model.model_fields.items():
        alias = info.validation_alias
        choices = getattr(alias, "choices", None)
        if choices:
            names.update(str(c).upper() for c in choices if str(c).upper().startswith("TLA_"))
        else:
            names.add(f"{prefix}{name}".upper())
    return names


def command(name: str) -> click.Command:
    """The `tla` subcommand `name` (loaded from the lazy registry)."""
    with click.Context(cli) as ctx:
        cmd = cli.get_command(ctx, name)
    assert cmd is not None, f"tla has no command {name!r} (registered: {sorted(COMMANDS)})"
    return cmd


def command_env(name: str) -> set[str]:
    """Variables a `tla` command reads: its options' envvars, the Zenoh settings, the root
    group's (named in its options' help), and the HMI's settings for `tla hmi`."""
    names = settings_env(ZenohSettings)
    for param in [*cli.params, *command(name).params]:
        envvar = getattr(param, "envvar", None)
        if isinstance(envvar, str):
            names.add(envvar)
        elif isinstance(envvar, list | tuple):
            names.update(envvar)
        names.update(re.findall(r"\bTLA_[A-Z_]+\b", getattr(param, "help", None) or ""))
    if name == "hmi":
        names |= settings_env(HmiSettings)
    return names


def parse_tla(args: list[str], env: Mapping[str, str] | None = None) -> click.Context:
    """Parse `tla ARGS` exactly as the container would (options, types, callbacks), without
    running it; `env` is the container's environment for envvar-backed options."""
    assert args, "empty command"
    name, rest = args[0], args[1:]
    cmd = command(name)
    saved = dict(os.environ)
    try:
        for key in [k for k in os.environ if k.startswith("TLA_")]:
            del os.environ[key]
        os.environ.update({k: v for k, v in (env or {}).items() if k.startswith("TLA_")})
        os.environ.pop("TLA_ZENOH_CONFIG", None)  # a container path; checked on its own
        return cmd.make_context(name, list(rest))
    finally:
        os.environ.clear()
        os.environ.update(saved)


_COMPOSE_VAR = re.compile(r"\$\{([A-Z0-9_]+)(?::?([-?])([^}]*))?\}")


def interpolate(value: str, env: Mapping[str, str] | None = None) -> str:
    """Compose interpolation of `${VAR}`, `${VAR:-default}`, `${VAR:?error}` with `env`."""

    def sub(m: re.Match[str]) -> str:
        name, op, arg = m.group(1), m.group(2), m.group(3) or ""
        if env and env.get(name):
            return env[name]
        if op == "-":
            return arg
        raise AssertionError(f"${{{name}}} has no default and is not set ({arg})")

    return _COMPOSE_VAR.sub(sub, value)


def expand_k8s(value: str, env: Mapping[str, str]) -> str:
    """Kubernetes `$(VAR)` expansion in command/args from the container's env."""

    def sub(m: re.Match[str]) -> str:
        assert m.group(1) in env, f"$({m.group(1)}) is not in the container's env"
        return env[m.group(1)]

    return re.sub(r"\$\(([A-Za-z_][A-Za-z0-9_]*)\)", sub, value)


def shard_set(values: Iterable[str]) -> tuple[int, set[int]]:
    """(N, {k}) of `--shard k/N` values; asserts one N."""
    pairs = [tuple(int(x) for x in v.split("/")) for v in values]
    ns = {n for _, n in pairs}
    assert len(ns) == 1, f"shards of different N: {sorted(values)}"
    return ns.pop(), {k for k, _ in pairs}


def option_value(args: list[str], option: str) -> str:
    """The value following `option` in an argument list."""
    assert option in args, f"{option} not in {args}"
    return args[args.index(option) + 1]
