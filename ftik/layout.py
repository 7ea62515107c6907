r"""Declared layouts of flat float64 arrays, shared by Python and compiled code.

A compiled tick reads and writes a handful of small arrays (the joint velocity, the Jacobian,
the box, the warm start, options...). Passing each as its own argument costs ~0.1 µs per
argument at every call, so they travel packed into a few flat ``float64`` arrays. What each
array holds is **declared once**, as an :class:`Layout` (an ``IntEnum`` whose members are the
fields, in storage order, each with its shape, unit and meaning):

.. code-block:: python

    class Out(Layout):
        U = ("n",), "rad/s", "planned joint velocity"
        JACOBIAN = ("m", "n"), "m/rad", "task Jacobian"
        STATUS = (), "", "status code"

A shape holds integers and dimension names (``"n"`` joints, ``"m"`` task rows, ``"p"``
inequality rows, or any name of :data:`DIM_CODES` the layout's users agree on); the sizes are
given when an array is made. A field may hold a whole array of another layout (a *record*, e.g.
the problem a tick solved inside the tick's results): its shape is ``("record",)``, its size that
record's :meth:`Layout.size`, and the nested array has its own header, so the same accessors read
it once :func:`vec` has taken it out. Every array starts with a
**header**, three entries per field (offset, rows, columns), so that both sides locate a field the
same way, from the declaration and nothing else:

* Python: :meth:`Layout.new` makes an array (header written), :meth:`Layout.view` returns a
  field as a numpy view of it (the declared shape), :meth:`Layout.views` all of them by name;
* compiled code (numba): :func:`vec`, :func:`mat`, :func:`get`, :func:`put` with the field
  itself (``vec(out, Out.U)``; numba reads an ``IntEnum`` member as its integer), and
  :func:`stamp` writes the header into a fresh array from :meth:`Layout.table`.

No code outside this module computes an offset. A field's index is its member's value, so a new
field is one line in the declaration.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any, cast

import numba as nb
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Entries of the header per field: offset, rows, columns.
HEADER = 3
#: How :meth:`Layout.table` encodes a dimension name (negative; a non-negative entry is a size).
DIM_CODES = {"n": -1, "m": -2, "rows": -3, "width": -4, "k": -5, "p": -6, "record": -7}


def constant(value: int | bool) -> Any:
    """``value`` as a numpy scalar, for module constants that compiled code passes to other
    compiled functions: numba types a Python int or bool as a literal and compiles the callee
    once per value, but a numpy scalar as a plain ``int64`` / ``bool``. Typed for Python as the
    value's own type."""
    return cast(Any, np.bool_(value) if isinstance(value, bool) else np.int64(value))


class Layout(IntEnum):
    """Base of a declared layout: subclass it with one member per field (module doc).

    Each member is declared as ``NAME = shape, unit, doc`` (``shape`` a tuple of at most two
    sizes or dimension names of :data:`DIM_CODES`; ``()`` for a scalar). Its value is its index.
    """

    shape: tuple[int | str, ...]
    unit: str
    doc: str

    def __new__(cls, shape: tuple[int | str, ...] = (), unit: str = "", doc: str = "") -> Layout:
        value = len(cls.__members__)
        obj = int.__new__(cls, value)
        obj._value_ = value
        if len(shape) > 2 or any(isinstance(s, str) and s not in DIM_CODES for s in shape):
            raise ValueError(f"{cls.__name__}: shape {shape!r} needs at most 2 sizes or names of {list(DIM_CODES)}")
        obj.shape = tuple(shape)
        obj.unit = unit
        obj.doc = doc
        return obj

    # ------------------------------------------------------------------ sizes

    @classmethod
    def dims(cls, field: Layout, sizes: dict[str, int]) -> tuple[int, int]:
        """``(rows, columns)`` of ``field`` for the given dimension sizes (a vector is (r, 1), a
        scalar (1, 1))."""
        got = [s if isinstance(s, int) else int(sizes[s]) for s in field.shape]
        rows, cols = (got + [1, 1])[:2] if got else (1, 1)
        return rows, cols

    @classmethod
    def header(cls, **sizes: int) -> Array:
        """The header (``HEADER`` entries per field) for these dimension sizes."""
        head = np.empty(HEADER * len(cls))
        offset = HEADER * len(cls)
        for f in cls:
            rows, cols = cls.dims(f, sizes)
            head[HEADER * f : HEADER * f + HEADER] = (offset, rows, cols)
            offset += rows * cols
        return head

    @classmethod
    def size(cls, **sizes: int) -> int:
        """Entries of an array of this layout (header included)."""
        head = cls.header(**sizes)
        last = HEADER * (len(cls) - 1)
        return int(head[last] + head[last + 1] * head[last + 2])

    @classmethod
    def new(cls, **sizes: int) -> Array:
        """A zeroed array of this layout for these dimension sizes, header written."""
        head = cls.header(**sizes)
        buf = np.zeros(cls.size(**sizes))
        buf[: head.shape[0]] = head
        return buf

    @classmethod
    def table(cls) -> tuple[tuple[int, int], ...]:
        """The declaration as integers for compiled code (:func:`stamp`): per field ``(rows,
        columns)``, each a size (>= 0) or a dimension code of :data:`DIM_CODES` (< 0)."""
        out: list[tuple[int, int]] = []
        for f in cls:
            codes = [s if isinstance(s, int) else DIM_CODES[s] for s in f.shape]
            out.append((codes + [1, 1])[0:2] if codes else (1, 1))  # type: ignore[arg-type]
        return tuple((int(r), int(c)) for r, c in out)

    # ------------------------------------------------------------------ views

    def view(self, buf: Array) -> Array:
        """This field of ``buf`` as a numpy view of its declared shape (a scalar: shape ())."""
        k = HEADER * int(self)
        o, rows, cols = int(buf[k]), int(buf[k + 1]), int(buf[k + 2])
        flat = buf[o : o + rows * cols]
        if not self.shape:
            return flat.reshape(())
        return flat if len(self.shape) == 1 else flat.reshape(rows, cols)

    def get(self, buf: Array) -> float:
        """A scalar field's value."""
        return float(buf[int(buf[HEADER * int(self)])])

    def set(self, buf: Array, value: float) -> None:
        """Write a scalar field."""
        buf[int(buf[HEADER * int(self)])] = value

    @classmethod
    def views(cls, buf: Array) -> dict[str, Any]:
        """Every field of ``buf`` by lower-case name: numpy views, scalars as floats."""
        return {f.name.lower(): (f.get(buf) if not f.shape else f.view(buf)) for f in cls}

    @classmethod
    def describe(cls) -> str:
        """The declaration as a table (name, shape, unit, meaning), for docs and debugging."""
        rows = [f"{f.name.lower():22s} {str(f.shape):14s} {f.unit:8s} {f.doc}" for f in cls]
        return "\n".join(rows)


class Index:
    """Where every field of a layout sits in its arrays for given sizes, by lower-case field
    name: an ``int`` for a scalar, a ``slice`` (flat) otherwise, and ``size``. For Python code
    that reads many fields of many arrays of one shape (``out[idx.status]``): computed once from
    the declaration, the same offsets as the header."""

    size: int

    def __init__(self, layout: type[Layout], **sizes: int) -> None:
        head = layout.header(**sizes)
        for f in layout:
            k = HEADER * int(f)
            o, rows, cols = int(head[k]), int(head[k + 1]), int(head[k + 2])
            setattr(self, f.name.lower(), o if not f.shape else slice(o, o + rows * cols))
        self.size = layout.size(**sizes)

    def __getattr__(self, name: str) -> Any:  # the fields, set in __init__ (for type checkers)
        raise AttributeError(name)


# vec, get and put are ordinary kernels, not numba-inlined ones (inline="always"): numba re-reads
# and re-types an inlined function at every call site (343 inlinings of the four accessors in the
# kernels of `ftik run paper-circle`; without them the cold compile is about a sixth shorter),
# while LLVM inlines calls this small in the entry's own optimisation anyway (docs/installation.md).
# mat stays inlined: its reshape (numba's runtime helper and the error path) makes it too big for
# LLVM to inline, and 37 calls to it remained in the tick's machine code (objdump -dr).
@nb.njit(cache=True, error_model="numpy", nogil=True)
def vec(buf: Array, field: int) -> Array:  # pragma: no cover - compiled
    """Field ``field`` of ``buf`` as a flat view (a matrix row-major)."""
    k = HEADER * field
    o = int(buf[k])
    return buf[o : o + int(buf[k + 1]) * int(buf[k + 2])]


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def mat(buf: Array, field: int) -> Array:  # pragma: no cover - compiled
    """Field ``field`` of ``buf`` as a (rows, columns) view."""
    k = HEADER * field
    o = int(buf[k])
    rows = int(buf[k + 1])
    cols = int(buf[k + 2])
    return buf[o : o + rows * cols].reshape((rows, cols))


@nb.njit(cache=True, error_model="numpy", nogil=True)
def get(buf: Array, field: int) -> float:  # pragma: no cover - compiled
    """Scalar field ``field`` of ``buf``."""
    return buf[int(buf[HEADER * field])]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def put(buf: Array, field: int, value: float) -> None:  # pragma: no cover - compiled
    """Write scalar field ``field`` of ``buf``."""
    buf[int(buf[HEADER * field])] = value


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def stamp(buf: Array, table: tuple[tuple[int, int], ...], sizes: tuple[int, ...]) -> None:  # pragma: no cover
    """Write the header of a layout (its :meth:`Layout.table`) for these sizes into ``buf``,
    which must be :meth:`Layout.size` long: what :meth:`Layout.new` does, for a fresh array in
    compiled code. ``sizes`` holds the size of every dimension of :data:`DIM_CODES` in its order
    (a dimension code ``c`` < 0 is ``sizes[-c - 1]``; unused ones 0)."""
    offset = HEADER * len(table)
    for f in range(len(table)):
        r = table[f][0]
        c = table[f][1]
        r = r if r >= 0 else sizes[-r - 1]
        c = c if c >= 0 else sizes[-c - 1]
        buf[HEADER * f] = offset
        buf[HEADER * f + 1] = r
        buf[HEADER * f + 2] = c
        offset += r * c


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def table_size(table: tuple[tuple[int, int], ...], sizes: tuple[int, ...]) -> int:  # pragma: no cover - compiled
    """Entries of an array of the layout ``table`` for these sizes (:meth:`Layout.size`, in
    compiled code; ``sizes`` as for :func:`stamp`)."""
    total = HEADER * len(table)
    for f in range(len(table)):
        r = table[f][0]
        c = table[f][1]
        total += (r if r >= 0 else sizes[-r - 1]) * (c if c >= 0 else sizes[-c - 1])
    return total
