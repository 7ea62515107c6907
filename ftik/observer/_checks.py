"""Parameter check shared by the observer's config dataclasses."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidInput


def count(value: int, name: str, least: int) -> int:
    """Return ``value`` as an int after checking it is an integer (not a bool) >= ``least``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < least:
        raise InvalidInput(f"{name} must be an integer >= {least}, got {value!r}")
    return int(value)


def per_joint(n: int, **arrays: NDArray[np.generic]) -> None:
    """Raise :class:`InvalidInput` unless every array has shape ``(n,)``: the compiled ticks index
    them without bounds checks."""
    bad = {name: a.shape for name, a in arrays.items() if a.shape != (n,)}
    if bad:
        raise InvalidInput(f"expected one value per joint, shape ({n},) (reset first), got {bad}")
