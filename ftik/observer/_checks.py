"""Parameter check shared by the observer's config dataclasses."""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInput


def count(value: int, name: str, least: int) -> int:
    """Return ``value`` as an int after checking it is an integer (not a bool) >= ``least``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < least:
        raise InvalidInput(f"{name} must be an integer >= {least}, got {value!r}")
    return int(value)
