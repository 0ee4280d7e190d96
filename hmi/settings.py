"""Settings of the HMI (pydantic-settings), created once and failing fast on bad values.

Environment variables: `TLA_SITE` (or `TLA_HMI_SITE`), `TLA_HMI_HTTP` (``HOST:PORT``),
`TLA_HMI_PUSH_HZ`, `TLA_HMI_STALE_AFTER_S`, ... (one per field, prefix `TLA_HMI_`); the Zenoh
connection comes from `services.common.zenoh_setup.ZenohSettings` (`TLA_CONNECT`, ...).
"""

import os
import re
import socket

from pydantic import AliasChoices, Field, ValidationInfo, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.common.zenoh_setup import ZenohSettings
from services.contract.ids import ID_PATTERN, check_id
from services.contract.keys import DEFAULT_SITE

DEFAULT_HTTP = "127.0.0.1:8000"


def parse_host_port(value: str) -> tuple[str, int]:
    """``HOST:PORT`` (or ``[v6]:PORT``) as (host, port); raise ValueError naming the problem."""
    host, sep, port_text = value.strip().rpartition(":")
    if not sep or not host or not port_text.isdigit():
        raise ValueError(f"http address {value!r} must look like HOST:PORT, e.g. {DEFAULT_HTTP}")
    port = int(port_text)
    if not 0 <= port <= 65535:
        raise ValueError(f"http port {port} is not in 0..65535")
    return host.strip("[]"), port


def default_instance() -> str:
    """`hmi-<host>-<pid>` reduced to id characters (letters, digits, `-`, `_`)."""
    host = re.sub(r"[^A-Za-z0-9_-]", "-", socket.gethostname())[:60] or "host"
    name = f"{host}-{os.getpid()}"
    return name if ID_PATTERN.fullmatch(name) else f"pid-{os.getpid()}"


class HmiSettings(BaseSettings):
    """How the HMI runs: which site it shows, where it listens, how often it pushes."""

    model_config = SettingsConfigDict(env_prefix="TLA_HMI_", extra="ignore")

    site: str = Field(
        DEFAULT_SITE,
        validation_alias=AliasChoices("site", "TLA_HMI_SITE", "TLA_SITE"),
        description="edge site id whose key space is shown",
    )
    http: str = Field(DEFAULT_HTTP, description="HOST:PORT the HTTP server listens on")
    instance: str = Field(
        default_factory=default_instance, description="instance id in alive/stats keys"
    )
    push_hz: float = Field(5.0, gt=0.0, le=50.0, description="max WebSocket snapshots per s")
    heartbeat_s: float = Field(
        1.0, gt=0.0, le=10.0, description="a snapshot is sent at least this often, s"
    )
    stale_after_s: float = Field(2.0, gt=0.0, description="data older than this is stale, s")
    stats_period_s: float = Field(2.0, gt=0.0, description="period of the stats get, s")
    history_s: float = Field(300.0, gt=0.0, description="trajectory/phase history kept, s")
    forget_after_s: float = Field(
        600.0, gt=0.0, description="a silent vehicle is dropped after this long, s"
    )
    max_vehicles: int = Field(1000, ge=1, description="most vehicles tracked at once")
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)

    @field_validator("site", "instance")
    @classmethod
    def _id(cls, value: str, info: ValidationInfo) -> str:
        return check_id(value, f"{info.field_name} id")

    @field_validator("http")
    @classmethod
    def _http(cls, value: str) -> str:
        parse_host_port(value)
        return value

    @property
    def host(self) -> str:
        """Host part of `http`."""
        return parse_host_port(self.http)[0]

    @property
    def port(self) -> int:
        """Port part of `http` (0: any free port)."""
        return parse_host_port(self.http)[1]
