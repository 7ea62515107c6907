"""Fields of a slotted dataclass that a subclass makes on their first read.

A controller tick at 1 kHz, or a solve in a user's loop, returns a record (:class:`ftik.Step`,
:class:`ftik.Solution`) most of whose fields nobody reads; a subclass keeps the array they are
read from and fills each field's own slot when it is first read (:func:`lazy_slot`). The record
behaves as the dataclass: every field reads the same value each time, can be assigned, and shows
in ``repr``, ``==`` and pickling.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def lazy_slot(base: type, name: str, make: Callable[[Any], Any], doc: str) -> property:
    """The field ``name`` of the slotted dataclass ``base``, made by ``make(record)`` on its first
    read and kept in the field's own slot (a subclass's class attribute)."""
    slot = base.__dict__[name]  # the dataclass's slot descriptor

    def get(self: Any) -> Any:
        try:
            return slot.__get__(self, base)
        except AttributeError:  # not read yet
            value = make(self)
            slot.__set__(self, value)
            return value

    def put(self: Any, value: Any) -> None:
        slot.__set__(self, value)

    return property(get, put, doc=doc)
