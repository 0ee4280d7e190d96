"""Running an async service: in the foreground until SIGINT/SIGTERM, or in a background thread.

A service is an `async def main(stop: asyncio.Event) -> None` that returns once `stop` is set,
after releasing what it holds. `run_until_signalled` is what a CLI command calls (a signal sets
`stop`, so the command returns normally and exits 0); `BackgroundService` runs one in a thread
with its own event loop (tests, and `tla demo` with several services in one process).
"""

import asyncio
import contextlib
import signal
import threading
from collections.abc import Awaitable, Callable

AsyncMain = Callable[[asyncio.Event], Awaitable[None]]

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def run_until_signalled(main: AsyncMain) -> None:
    """Run `main(stop)` on a new event loop; SIGINT and SIGTERM set `stop`."""

    async def wrapper() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in STOP_SIGNALS:
            loop.add_signal_handler(sig, stop.set)
        try:
            await main(stop)
        finally:
            for sig in STOP_SIGNALS:
                loop.remove_signal_handler(sig)

    asyncio.run(wrapper())


class BackgroundService:
    """Runs `main(stop)` in a daemon thread on its own loop until `stop()` is called.

    An exception raised by `main` is re-raised by `stop()`.
    """

    def __init__(self, main: AsyncMain, name: str = "service") -> None:
        self._main = main
        self._name = name
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._started = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def _run(self) -> None:
        async def wrapper() -> None:
            self._loop = asyncio.get_running_loop()
            self._stop = asyncio.Event()
            self._started.set()
            await self._main(self._stop)

        try:
            asyncio.run(wrapper())
        except BaseException as exc:  # handed to the caller of stop()
            self._error = exc
        finally:
            self._started.set()

    def start(self) -> "BackgroundService":
        """Start the thread and wait until its loop runs."""
        self._thread.start()
        self._started.wait()
        return self

    def stop(self, timeout_s: float = 10.0) -> None:
        """Ask `main` to return, wait for the thread, and re-raise what `main` raised."""
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None and self._thread.is_alive():
            with contextlib.suppress(RuntimeError):  # the loop already finished
                loop.call_soon_threadsafe(stop.set)
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            raise TimeoutError(f"{self._name} did not stop within {timeout_s} s")
        if self._error is not None:
            raise self._error

    @property
    def running(self) -> bool:
        """Whether the thread is still running."""
        return self._thread.is_alive()

    def __enter__(self) -> "BackgroundService":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
