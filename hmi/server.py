"""Running the HMI app under uvicorn: in the caller's asyncio loop, or in a thread of its own.

In another process's asyncio loop (what `tla demo` does, sharing its Zenoh session)::

    app = create_app(HmiSettings(site="demo", http="127.0.0.1:8000"), session=session)
    server = uvicorn_server(app, "127.0.0.1", 8000)
    task = asyncio.create_task(server.serve())
    ...
    server.should_exit = True      # graceful stop: websockets closed, lifespan shut down
    await task

`server.serve()` run from the main thread captures SIGINT/SIGTERM itself (uvicorn re-raises
them once it has stopped); from another thread it leaves signals alone.

In a background thread with its own loop (tests, synchronous callers)::

    with HmiThread(app, "127.0.0.1", 0) as hmi:   # port 0: any free port
        print(hmi.url)                             # http://127.0.0.1:PORT

The listening socket is bound by `HmiThread` with SO_REUSEADDR, so a stopped HMI can be
started again on the same port at once (`HmiThread(new_app, port=old.port)`).
"""

import asyncio
import socket
import threading
from types import TracebackType

import uvicorn
from fastapi import FastAPI

GRACEFUL_SHUTDOWN_S = 3


def uvicorn_server(app: FastAPI, host: str, port: int) -> uvicorn.Server:
    """A uvicorn server for `app`; logging goes through the root logger (`tla --log-level`)."""
    config = uvicorn.Config(
        app,
        host=host,
        port=port,
        log_config=None,
        lifespan="on",
        ws="websockets-sansio",
        timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S,
    )
    return uvicorn.Server(config)


def bind_socket(host: str, port: int) -> socket.socket:
    """A TCP socket bound to (host, port) with SO_REUSEADDR (port 0: a free one)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.set_inheritable(True)
    return sock


class HmiThread:
    """`app` served by uvicorn in a daemon thread with its own asyncio loop."""

    def __init__(self, app: FastAPI, host: str = "127.0.0.1", port: int = 0) -> None:
        self.app = app
        self.host = host
        self._sock = bind_socket(host, port)
        self.port: int = self._sock.getsockname()[1]
        self.server = uvicorn_server(app, host, self.port)
        self._thread = threading.Thread(target=self._run, name=f"hmi-{self.port}", daemon=True)
        self._error: BaseException | None = None

    @property
    def url(self) -> str:
        """Base URL, e.g. ``http://127.0.0.1:8000``."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    def _run(self) -> None:
        try:
            asyncio.run(self.server.serve(sockets=[self._sock]))
        except BaseException as exc:  # reported by start()/stop() in the caller's thread
            self._error = exc
        finally:
            self._sock.close()

    def start(self, timeout_s: float = 15.0) -> "HmiThread":
        """Start serving; return once the app is up (its lifespan has started)."""
        self._thread.start()
        waited = 0.0
        while not self.server.started:
            if not self._thread.is_alive() or waited > timeout_s:
                self.stop()
                raise RuntimeError(f"HMI did not start on {self.url}: {self._error!r}")
            self._thread.join(0.02)
            waited += 0.02
        return self

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop gracefully and wait for the thread; raise if it does not end."""
        self.server.should_exit = True
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        if self._thread.is_alive():
            self.server.force_exit = True
            self._thread.join(2.0)
            raise RuntimeError(f"HMI on {self.url} did not stop within {timeout_s} s")

    def __enter__(self) -> "HmiThread":
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
