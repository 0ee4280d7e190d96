"""`MessageError`: a message that is dropped and counted, with a short reason for the counters.

Raised by the pure cores (SPaT table, friction map, speed limits) and by the decoding adapters
(`services.common.zenoh_io`); the Zenoh adapters catch it, count it under the message's key
pattern and reason (`services.common.counters`), and carry on with the last good state.
"""

import re

_REASON = re.compile(r"[a-z0-9-]{1,40}")


class MessageError(ValueError):
    """A message that cannot be accepted; `reason` is a counter label like ``older-than-current``.

    The message (``str(exc)``) says what was wrong with that particular message, for the log.
    """

    def __init__(self, reason: str, message: str) -> None:
        if not _REASON.fullmatch(reason):
            raise ValueError(f"reason {reason!r} must be 1-40 of a-z, 0-9 or '-'")
        super().__init__(message)
        self.reason = reason
