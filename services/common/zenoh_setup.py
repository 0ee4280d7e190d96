"""One way to build a `zenoh.Config` for every service, from flags or `TLA_*` variables.

Common flags (every service's CLI adds them with `zenoh_options`):

    --connect EP       endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447
    --listen EP        endpoint to listen on (repeatable)
    --zenoh-config F   a Zenoh JSON5 configuration file, applied first
    --mode M           peer | client | router (default peer); also --zenoh-mode, the only
                       spelling on commands whose --mode is the advice mode (advisory, demo)
    --multicast        enable multicast scouting (off by default)

The same settings come from the environment: `TLA_CONNECT` / `TLA_LISTEN` (comma-separated or a
JSON list), `TLA_ZENOH_CONFIG`, `TLA_MODE`, `TLA_MULTICAST`. A flag wins over its variable.
Multicast scouting is off unless asked, so services never discover strangers on a LAN by
accident; with neither `--connect` nor `--listen` a peer sees only itself.
"""

import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar, overload

import click
import zenoh
from pydantic import BeforeValidator, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

F = TypeVar("F", bound=Callable[..., Any])


def _split_endpoints(value: Any) -> Any:
    if isinstance(value, str):
        text = value.strip()
        if text.startswith("["):
            return json.loads(text)
        return [part.strip() for part in text.split(",") if part.strip()]
    return value


Endpoints = Annotated[list[str], NoDecode, BeforeValidator(_split_endpoints)]


class ZenohSettings(BaseSettings):
    """How a service joins the Zenoh network."""

    model_config = SettingsConfigDict(env_prefix="TLA_", extra="ignore")

    connect: Endpoints = []
    listen: Endpoints = []
    zenoh_config: Path | None = None
    mode: Literal["peer", "client", "router"] = "peer"
    multicast: bool = False

    @field_validator("connect", "listen")
    @classmethod
    def _endpoints_well_formed(cls, value: list[str]) -> list[str]:
        for ep in value:
            proto, sep, addr = ep.partition("/")
            if not sep or not proto or not addr:
                raise ValueError(f"endpoint {ep!r} must look like tcp/HOST:PORT")
        return value

    @field_validator("zenoh_config")
    @classmethod
    def _config_exists(cls, value: Path | None) -> Path | None:
        if value is not None and not value.is_file():
            raise ValueError(f"Zenoh configuration file {value} does not exist")
        return value


def build_config(settings: ZenohSettings) -> zenoh.Config:
    """A `zenoh.Config` for `settings`: the file first, then mode, endpoints and scouting.

    A mode or multicast setting that the configuration file states is kept unless a flag or
    a `TLA_*` variable sets it too; where neither says anything, the mode is `peer` and
    multicast scouting is off (Zenoh's own default would be on).
    """
    conf = (
        zenoh.Config.from_file(str(settings.zenoh_config))
        if settings.zenoh_config
        else zenoh.Config()
    )
    explicit = settings.model_fields_set
    if "mode" in explicit or conf.get_json("mode") == "null":
        conf.insert_json5("mode", json.dumps(settings.mode))
    if settings.connect:
        conf.insert_json5("connect/endpoints", json.dumps(settings.connect))
    if settings.listen:
        conf.insert_json5("listen/endpoints", json.dumps(settings.listen))
    if "multicast" in explicit or conf.get_json("scouting/multicast/enabled") == "null":
        conf.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast))
    return conf


def settings_from_cli(
    connect: tuple[str, ...],
    listen: tuple[str, ...],
    zenoh_config: Path | None,
    mode: str | None,
    multicast: bool | None,
) -> ZenohSettings:
    """Merge CLI flags over `TLA_*` variables; raise `click.BadParameter` on bad values."""
    overrides: dict[str, Any] = {}
    if connect:
        overrides["connect"] = list(connect)
    if listen:
        overrides["listen"] = list(listen)
    if zenoh_config is not None:
        overrides["zenoh_config"] = zenoh_config
    if mode is not None:
        overrides["mode"] = mode
    if multicast is not None:
        overrides["multicast"] = multicast
    try:
        return ZenohSettings(**overrides)
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from exc


@overload
def zenoh_options(func: F, *, mode_alias: bool = True) -> F: ...
@overload
def zenoh_options(func: None = None, *, mode_alias: bool = True) -> Callable[[F], F]: ...
def zenoh_options(func: F | None = None, *, mode_alias: bool = True) -> F | Callable[[F], F]:
    """Add the common Zenoh flags to a click command; the command receives `zenoh_settings`.

    The Zenoh mode is `--zenoh-mode` on every command, and also `--mode` unless
    `mode_alias=False` — for the commands whose `--mode` is the advice mode (`tla advisory`,
    `tla demo`: `--mode mtla|nmpc`). Use as `@zenoh_options` or `@zenoh_options(mode_alias=False)`.
    """
    if func is None:

        def decorate(f: F) -> F:
            return zenoh_options(f, mode_alias=mode_alias)

        return decorate
    mode_names = ("--mode", "--zenoh-mode") if mode_alias else ("--zenoh-mode",)
    options = [
        click.option(
            "--connect",
            multiple=True,
            metavar="EP",
            help="Zenoh endpoint to connect to (repeatable).",
        ),
        click.option(
            "--listen",
            multiple=True,
            metavar="EP",
            help="Zenoh endpoint to listen on (repeatable).",
        ),
        click.option(
            "--zenoh-config",
            type=click.Path(exists=True, dir_okay=False, path_type=Path),
            default=None,
            help="Zenoh JSON5 configuration file.",
        ),
        click.option(
            *mode_names,
            "zenoh_mode",
            type=click.Choice(["peer", "client", "router"]),
            default=None,
            help="Zenoh mode (default peer).",
        ),
        click.option(
            "--multicast/--no-multicast", default=None, help="Multicast scouting (default off)."
        ),
    ]

    def wrapper(
        *args: Any,
        connect: tuple[str, ...],
        listen: tuple[str, ...],
        zenoh_config: Path | None,
        zenoh_mode: str | None,
        multicast: bool | None,
        **kwargs: Any,
    ) -> Any:
        settings = settings_from_cli(connect, listen, zenoh_config, zenoh_mode, multicast)
        return func(*args, zenoh_settings=settings, **kwargs)

    wrapper.__name__ = func.__name__
    wrapper.__doc__ = func.__doc__
    out: Any = wrapper
    for opt in reversed(options):
        out = opt(out)
    return out  # type: ignore[no-any-return]
