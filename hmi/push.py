"""WebSocket push: one sender per page, woken when the state changes, rate-limited.

Zenoh's callback threads hand each message to the app's asyncio loop
(`services.common.zenoh_io.AsyncBridge`, i.e. `loop.call_soon_threadsafe`); there the state is
updated and `Changes.changed()` wakes every sender. A sender sends a JSON snapshot, then waits at
least 1/`push_hz` s and at most `heartbeat_s` s for the next change: the browser gets at most
`push_hz` snapshots per second while data flows and one per `heartbeat_s` when nothing moves,
so a page that hears nothing for longer knows its connection is gone.
"""

import asyncio
import contextlib
import logging
from collections.abc import Callable

from fastapi import WebSocket

log = logging.getLogger(__name__)


class Changes:
    """A version counter whose waiters wake on each change (use on one loop only)."""

    def __init__(self) -> None:
        self.version = 0
        self._event = asyncio.Event()

    def changed(self) -> None:
        """The state changed: wake every waiter."""
        self.version += 1
        event, self._event = self._event, asyncio.Event()
        event.set()

    async def wait(self, since: int, timeout_s: float) -> None:
        """Return when `version` differs from `since`, or after `timeout_s` s."""
        if self.version != since or timeout_s <= 0.0:
            return
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._event.wait(), timeout_s)


async def _send_loop(
    ws: WebSocket,
    snapshot: Callable[[], str],
    changes: Changes,
    push_hz: float,
    heartbeat_s: float,
) -> None:
    min_dt = 1.0 / push_hz
    while True:
        seen = changes.version
        await ws.send_text(snapshot())
        await asyncio.sleep(min_dt)
        await changes.wait(seen, heartbeat_s - min_dt)


async def _receive_until_closed(ws: WebSocket) -> None:
    while True:
        message = await ws.receive()
        if message["type"] == "websocket.disconnect":
            return


async def serve_socket(
    ws: WebSocket,
    snapshot: Callable[[], str],
    changes: Changes,
    *,
    push_hz: float,
    heartbeat_s: float,
) -> None:
    """Accept `ws` and push `snapshot()` until the client goes or sending fails."""
    await ws.accept()
    sender = asyncio.create_task(_send_loop(ws, snapshot, changes, push_hz, heartbeat_s))
    receiver = asyncio.create_task(_receive_until_closed(ws))
    done, pending = await asyncio.wait({sender, receiver}, return_when=asyncio.FIRST_COMPLETED)
    for task in pending:
        task.cancel()
    for task in pending:
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await task
    for task in done:
        exc = task.exception()
        if exc is not None:
            log.debug("websocket %s ended: %s: %s", ws.url.path, type(exc).__name__, exc)
