"""Identifiers used inside key expressions (KEYSPACE.md: letters, digits, `-` and `_`).

An id becomes one chunk of a Zenoh key expression, so it must never contain `/` (a chunk
separator), `*`, `$`, `#`, `?`, `@` (wildcard or reserved characters) or whitespace.
"""

import re
from typing import Annotated

from pydantic import Field

ID_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,128}")
"""What a site, road, signal, vehicle, service or instance id may be made of."""


class InvalidIdError(ValueError):
    """An id that cannot be one chunk of a key expression."""


def check_id(value: str, what: str = "id") -> str:
    """Return `value` unchanged if it is a well-formed id, else raise `InvalidIdError`.

    `what` names the id in the message (e.g. ``"vehicle id"``).
    """
    if not isinstance(value, str):
        raise InvalidIdError(f"{what} must be a string, got {type(value).__name__}")
    if not ID_PATTERN.fullmatch(value):
        shown = repr(value) if len(value) <= 40 else repr(value[:40] + "…")
        raise InvalidIdError(
            f"{what} {shown} is not a valid id: use 1-128 letters, digits, '-' or '_' "
            "(no '/', '*', '$', '#', '?', '@' or whitespace)"
        )
    return value


Id = Annotated[
    str, Field(pattern=r"^[A-Za-z0-9_-]{1,128}$", description="id: letters, digits, - or _")
]
"""A pydantic field type for ids (the same rule as `check_id`); errors name the field."""
