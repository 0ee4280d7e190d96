"""Thin typed Zenoh adapters shared by every service: put a contract model, subscribe and
decode with counting, answer queries, liveliness tokens, and a bridge to asyncio.

- `put_model` publishes a model with its contract encoding (`codec.encode`).
- `declare_model_subscriber` decodes each sample into a model, checks that the ids in the key
  match the payload's (`{signal}` = `signal_id`, `{road}` = `road_id`, `{vehicle}` =
  `vehicle_id`, else `id-mismatch`), hands valid messages to a handler and counts every
  message: accepted when the handler returns, rejected with the `MessageError.reason` it raises
  (or the decoding reason: `bad-kind`, `bad-key`, `bad-encoding`, `bad-json`, `invalid`).
  A handler that fails unexpectedly is logged and counted as `internal-error`; nothing a
  payload does escapes into Zenoh's threads.
- `declare_replier` answers queries in callback mode, replying inside the callback on each
  concrete key that intersects the query's key expression (a queryable on `tla/demo/map/**`
  also receives a get on `tla/demo/map/signal/*`, and Zenoh refuses replies on keys outside
  the query), then drops the query (`with query:`) so the querier is not left waiting.
- `declare_stats_queryable` answers `tla/{site}/stats/{service}/{instance}` with the
  `ServiceStats` JSON of a `Counters`: this is how every service exposes its counters.
- `declare_alive` declares the liveliness token `tla/{site}/alive/{service}/{instance}`.
- `AsyncBridge` moves work from Zenoh's callback threads onto an asyncio loop
  (`loop.call_soon_threadsafe`), so a service's state is only touched by its loop.
- `Declared` keeps references to declared entities (Zenoh undeclares an entity whose Python
  object is garbage-collected) and undeclares them in reverse order on close.
"""

import asyncio
import logging
from collections.abc import Callable, Iterable
from typing import Protocol, TypeVar

import zenoh

from services.common.counters import Counters
from services.common.rejects import MessageError
from services.contract import DecodeError, decode, encode, keys
from services.contract.ids import InvalidIdError
from services.contract.keys import KeyPattern
from services.contract.models import Contract

M = TypeVar("M", bound=Contract)
T = TypeVar("T")
E = TypeVar("E", bound="_Undeclarable")

log = logging.getLogger(__name__)

Encoded = tuple[str, bytes, str]
"""A reply ready to send: (concrete key, payload bytes, encoding string)."""


class _Undeclarable(Protocol):
    def undeclare(self) -> object: ...


def put_model(session: zenoh.Session, key: str, message: Contract) -> None:
    """Publish `message` on `key` as JSON with its contract encoding."""
    payload, encoding = encode(message)
    session.put(key, payload, encoding=encoding)


def encoded(key: str, message: Contract) -> Encoded:
    """`message` encoded for a reply or put on `key`."""
    payload, encoding = encode(message)
    return key, payload, encoding


def decode_sample(sample: zenoh.Sample, pattern: KeyPattern, model: type[M]) -> M:
    """The model in `sample`, checked against the ids of its key (see the module docstring).

    Raises `MessageError` with reason `bad-kind` (a DELETE), `bad-key` (not a key of `pattern`),
    `bad-encoding`, `bad-json`, `invalid` (codec reasons) or `id-mismatch`.
    """
    key = str(sample.key_expr)
    if sample.kind != zenoh.SampleKind.PUT:
        raise MessageError("bad-kind", f"{key}: {sample.kind} is not a put")
    try:
        ids = pattern.parse(key)
    except InvalidIdError as exc:
        raise MessageError("bad-key", str(exc)) from exc
    try:
        message = decode(model, sample.payload.to_bytes(), str(sample.encoding))
    except DecodeError as exc:
        raise MessageError(exc.reason, f"{key}: {exc}") from exc
    for placeholder, key_id in ids.items():
        field = f"{placeholder}_id"
        if field in type(message).model_fields:
            payload_id = getattr(message, field)
            if payload_id != key_id:
                raise MessageError(
                    "id-mismatch", f"{key}: payload {field} {payload_id!r} is not {key_id!r}"
                )
    return message


def run_handler(
    handler: Callable[[M], object], message: M, counters: Counters, pattern: str, key: str
) -> None:
    """Call `handler(message)` and count the outcome under `pattern`; never raises."""
    try:
        handler(message)
    except MessageError as exc:
        counters.reject(pattern, exc.reason, f"{key}: {exc}")
    except Exception as exc:
        log.exception("handler for %s failed on %s", pattern, key)
        counters.reject(pattern, "internal-error", f"{key}: {type(exc).__name__}: {exc}")
    else:
        counters.accept(pattern)


class AsyncBridge:
    """Schedules calls from any thread onto one asyncio loop (`call_soon_threadsafe`).

    Calls made after the loop has closed are dropped (this happens only while stopping).
    """

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop

    def call(self, fn: Callable[..., object], *args: object) -> None:
        """Run `fn(*args)` on the loop, soon."""
        try:
            self.loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:
            log.debug("loop closed; dropped a call to %s", getattr(fn, "__name__", fn))

    def wrap(self, fn: Callable[[T], object]) -> Callable[[T], None]:
        """A one-argument callback (e.g. for Zenoh) that runs `fn` on the loop."""

        def callback(item: T) -> None:
            self.call(fn, item)

        return callback


def declare_model_subscriber(
    session: zenoh.Session,
    key_expr: str,
    pattern: KeyPattern,
    model: type[M],
    handler: Callable[[M], object],
    *,
    counters: Counters,
    bridge: AsyncBridge | None = None,
) -> "zenoh.Subscriber[None]":
    """Subscribe `key_expr` (keys of `pattern`), decode each sample as `model` and pass valid
    messages to `handler` — on the bridge's loop if given, else in Zenoh's callback thread.

    Decoding happens in the callback thread; rejections are counted under `pattern.name`.
    """

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            message = decode_sample(sample, pattern, model)
        except MessageError as exc:
            counters.reject(pattern.name, exc.reason, str(exc))
            return
        except Exception as exc:
            log.exception("decoding a sample on %s failed", key)
            counters.reject(pattern.name, "internal-error", f"{key}: {type(exc).__name__}")
            return
        if bridge is None:
            run_handler(handler, message, counters, pattern.name, key)
        else:
            bridge.call(run_handler, handler, message, counters, pattern.name, key)

    return session.declare_subscriber(key_expr, on_sample)


def declare_replier(
    session: zenoh.Session,
    key_expr: str,
    replies: Callable[[], Iterable[Encoded]],
    *,
    complete: bool = True,
) -> "zenoh.Queryable[None]":
    """A queryable on `key_expr` that answers every query with those of `replies()` whose
    key intersects the query's key expression, one reply per key, inside the callback.

    `replies` is called in Zenoh's thread: it must be thread-safe (e.g. read an immutable
    snapshot). If it fails, the query gets an error reply instead of hanging.
    """

    def on_query(query: zenoh.Query) -> None:
        with query:
            try:
                wanted = query.key_expr
                for key, payload, encoding in replies():
                    if zenoh.KeyExpr(key).intersects(wanted):
                        query.reply(key, payload, encoding=encoding)
            except Exception as exc:
                log.exception("answering a query on %s failed", query.key_expr)
                query.reply_err(f"internal error: {type(exc).__name__}")

    return session.declare_queryable(key_expr, on_query, complete=complete)


def declare_stats_queryable(
    session: zenoh.Session, site: str, counters: Counters
) -> "zenoh.Queryable[None]":
    """Answer `tla/{site}/stats/{service}/{instance}` with `counters.snapshot()` as JSON."""
    key = keys.STATS.key(site=site, service=counters.service, instance=counters.instance)
    return declare_replier(session, key, lambda: [encoded(key, counters.snapshot())])


def declare_alive(
    session: zenoh.Session, site: str, service: str, instance: str
) -> zenoh.LivelinessToken:
    """The liveliness token `tla/{site}/alive/{service}/{instance}`, present while held."""
    key = keys.ALIVE_SERVICE.key(site=site, service=service, instance=instance)
    return session.liveliness().declare_token(key)


class Declared:
    """Holds declared Zenoh entities so they live as long as the service, then undeclares them
    in reverse order of declaration."""

    def __init__(self) -> None:
        self._items: list[_Undeclarable] = []

    def add(self, item: E) -> E:
        """Keep `item` (a subscriber, queryable, token, ...) and return it."""
        self._items.append(item)
        return item

    def close(self) -> None:
        """Undeclare everything held; errors (e.g. a session already closed) are logged."""
        while self._items:
            item = self._items.pop()
            try:
                item.undeclare()
            except Exception as exc:
                log.debug("undeclaring %r failed: %s", item, exc)

    def __len__(self) -> int:
        return len(self._items)
