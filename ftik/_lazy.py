"""Fields of a slotted dataclass that a subclass makes on their first read.

A controller tick at 1 kHz, or a solve in a user's loop, returns a record (:class:`ftik.Step`,
:class:`ftik.Solution`) most of whose fields nobody reads; a subclass keeps the array they are
read from and fills each field's own slot when it is first read (:func:`lazy_slot`). The record
behaves as the dataclass: every field reads the same value each time, can be assigned, and shows
in ``repr``, ``==`` and pickling.

Which fields are made is one integer of the record, ``_made`` (bit ``1 << i`` for the ``i``-th
lazy field), which its constructor sets to 0: not an unset slot's ``AttributeError``, whose
raising cost several µs, paid once per field and tick by a loop reading them every tick
(:func:`ftik.simulate`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def lazy_slot(base: type, name: str, bit: int, make: Callable[[Any], Any], doc: str) -> property:
    """The field ``name`` of the slotted dataclass ``base``, made by ``make(record)`` on its first
    read (while bit ``bit`` of the record's ``_made`` is clear) and kept in the field's own slot
    (a subclass's class attribute)."""
    slot = base.__dict__[name]  # the dataclass's slot descriptor
    read, write = slot.__get__, slot.__set__

    def get(self: Any) -> Any:
        if self._made & bit:
            return read(self, base)
        value = make(self)
        write(self, value)
        self._made |= bit
        return value

    def put(self: Any, value: Any) -> None:
        write(self, value)
        try:
            self._made |= bit
        except AttributeError:  # the dataclass's own __init__ (dataclasses.replace): no _made yet
            self._made = bit

    return property(get, put, doc=doc)


def plain(record: Any, base: type) -> tuple[type, tuple[Any, ...]]:
    """``__reduce__`` of a record with lazy fields: the plain dataclass ``base`` with every field
    made (a pickled or copied record needs no array behind it)."""
    from dataclasses import fields

    return base, tuple(getattr(record, f.name) for f in fields(base))
