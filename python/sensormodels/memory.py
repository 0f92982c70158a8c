"""The one memory budget: the most bytes one call may take for what it builds or returns (a
caster's table, a cast's output, a map, a decoded map image), checked before it allocates.

Every such call takes a ``memory_limit`` of its own; where it is not given, this budget holds:
:func:`set_memory_limit`'s, else the environment's ``SENSORMODELS_MEMORY_LIMIT`` (bytes; a
suffix K, M or G multiplies by 1024 per step), else 2 GiB.
"""

from __future__ import annotations

import os

from ._validation import count
from .errors import InvalidArgumentError

DEFAULT = 2 * 1024**3
ENVIRONMENT = "SENSORMODELS_MEMORY_LIMIT"
_set: int | None = None


def set_memory_limit(limit: int | None) -> None:
    """Set the budget in bytes (None: back to the environment's or the default)."""
    global _set
    _set = None if limit is None else count("limit", limit)


def memory_limit(given: int | None = None) -> int:
    """``given`` where a call names its own, else the budget."""
    if given is not None:
        return count("memory_limit", given)
    if _set is not None:
        return _set
    text = os.environ.get(ENVIRONMENT, "").strip()
    return DEFAULT if not text else _parse(text)


def _parse(text: str) -> int:
    scale = 1024 ** ("KMG".index(text[-1].upper()) + 1) if text[-1].upper() in "KMG" else 1
    digits = text[:-1] if scale > 1 else text
    if not digits.isdigit() or int(digits) < 1:
        raise InvalidArgumentError(
            f"{ENVIRONMENT}: {text!r}; expected a number of bytes (a suffix K, M or G allowed)"
        )
    return int(digits) * scale
