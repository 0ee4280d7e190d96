"""The site clock of the active map: "now" is the newest timestamp of the site's messages.

Rule (ARCHITECTURE.md: services take "now" from the messages, never from the wall clock, so a
simulated clock needs no extra machinery): `now` is the largest `timestamp` among the accepted
SPaT updates and vehicle samples (tyre reports, GPS fixes) of the site; None before the first.
It never goes backwards, and it only moves when a message arrives.

Guard: once the clock has a value, a message stamped more than `max_ahead_s` after it is
refused (`future-timestamp`); otherwise one message with a wild timestamp would make every
signal stale for good. The first message of a run is trusted.
"""

from services.common.rejects import MessageError

DEFAULT_MAX_AHEAD_S = 300.0
"""Largest step forward one message may make the site clock take, s."""


class MessageClock:
    """The newest message time seen, s (UNIX, or simulated seconds)."""

    def __init__(self, max_ahead_s: float = DEFAULT_MAX_AHEAD_S) -> None:
        if max_ahead_s <= 0:
            raise ValueError(f"max_ahead_s must be > 0, got {max_ahead_s}")
        self.max_ahead_s = max_ahead_s
        self._now: float | None = None

    @property
    def now(self) -> float | None:
        """The site's current time, s; None until the first message."""
        return self._now

    def check(self, t: float) -> None:
        """Raise `MessageError("future-timestamp")` if `t` is too far ahead of the clock."""
        if self._now is not None and t > self._now + self.max_ahead_s:
            raise MessageError(
                "future-timestamp",
                f"timestamp {t:.3f} is {t - self._now:.1f} s ahead of the site clock "
                f"{self._now:.3f} (at most {self.max_ahead_s:g} s allowed)",
            )

    def advance(self, t: float) -> float:
        """Move the clock to `t` if later; return the new `now`."""
        self._now = t if self._now is None else max(self._now, t)
        return self._now
