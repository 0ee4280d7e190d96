"""The change notifier that wakes WebSocket senders (`hmi.push.Changes`)."""

import asyncio
import time

from hmi.push import Changes


def test_wait_returns_on_change_or_timeout() -> None:
    async def scenario() -> tuple[float, float, float]:
        changes = Changes()
        seen = changes.version
        t0 = time.monotonic()
        await changes.wait(seen, 0.2)  # nothing changes: times out
        timed_out = time.monotonic() - t0
        loop = asyncio.get_running_loop()
        loop.call_later(0.05, changes.changed)
        t1 = time.monotonic()
        await changes.wait(seen, 5.0)  # woken by the change
        woken = time.monotonic() - t1
        t2 = time.monotonic()
        await changes.wait(seen, 5.0)  # already changed since `seen`: returns at once
        return timed_out, woken, time.monotonic() - t2

    timed_out, woken, immediate = asyncio.run(scenario())
    assert 0.15 < timed_out < 1.0
    assert woken < 1.0
    assert immediate < 0.05


def test_every_waiter_wakes() -> None:
    async def scenario() -> int:
        changes = Changes()
        seen = changes.version
        waiters = [asyncio.create_task(changes.wait(seen, 5.0)) for _ in range(5)]
        await asyncio.sleep(0.01)
        changes.changed()
        done, _ = await asyncio.wait(waiters, timeout=1.0)
        return len(done)

    assert asyncio.run(scenario()) == 5
