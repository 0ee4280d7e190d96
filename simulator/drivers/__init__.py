"""Simulated drivers and their registry.

`DRIVERS` maps a driver name (as given to `tla scenario run --driver`) to a factory returning a
fresh `Driver`. Factories import their module lazily, so a driver whose dependencies are missing
(e.g. the MTLA library not yet installed) only fails when it is asked for, with a clear error.
To add a driver: write `simulator/drivers/<name>.py` (see `simulator.drivers.base`) and add one
line below, e.g. ``"nmpc": lazy("simulator.drivers.nmpc:NmpcDriver"),``.
"""

import importlib
from collections.abc import Callable

from simulator.drivers.base import (
    Advice,
    Command,
    Driver,
    DriverContext,
    EdgeSample,
    Observation,
)

DriverFactory = Callable[[], Driver]


class DriverUnavailableError(RuntimeError):
    """A registered driver whose module cannot be loaded."""


def lazy(target: str) -> DriverFactory:
    """A factory for ``"module.path:ClassName"``, importing the module on first use."""
    module_name, attr = target.split(":")

    def factory() -> Driver:
        try:
            cls = getattr(importlib.import_module(module_name), attr)
        except ImportError as exc:
            raise DriverUnavailableError(f"cannot load {target}: {exc}") from exc
        driver: Driver = cls()
        return driver

    factory.__qualname__ = f"lazy({target})"
    return factory


DRIVERS: dict[str, DriverFactory] = {
    "baseline": lazy("simulator.drivers.baseline:BaselineDriver"),
    "mtla": lazy("simulator.drivers.mtla:MtlaDriver"),
    "nmpc": lazy("simulator.drivers.nmpc:NmpcDriver"),
}


def make_driver(name: str) -> Driver:
    """A fresh driver by registry name; KeyError if unknown, DriverUnavailableError if its
    module cannot be imported."""
    return DRIVERS[name]()


__all__ = [
    "DRIVERS",
    "Advice",
    "Command",
    "Driver",
    "DriverContext",
    "DriverFactory",
    "DriverUnavailableError",
    "EdgeSample",
    "Observation",
    "lazy",
    "make_driver",
]
