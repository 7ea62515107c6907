"""ftik._numba_link: a kernel's callees are optimised inside it, not once more on their own."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba as nb
import pytest

from ftik import _numba_link


def _in(module: str) -> Callable[[Callable[[float], float]], Any]:
    """njit a function as a kernel of ``module`` (fresh, not cached)."""

    def make(fn: Callable[[float], float]) -> Any:
        fn.__module__ = module
        return nb.njit(fn)

    return make


def _chain(module: str) -> tuple[Any, Any, Any]:
    """Three fresh kernels of ``module``: outer -> middle -> inner."""

    @_in(module)
    def inner(x: float) -> float:
        return math.sqrt(x * x + 1.0) / (x + 3.0)

    @_in(module)
    def middle(x: float) -> float:
        s = 0.0
        for k in range(4):
            s += inner(x + k)
        return s

    @_in(module)
    def outer(x: float) -> float:
        return middle(x) - inner(2.0 * x)

    return outer, middle, inner


@pytest.fixture
def optimised(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The names of the libraries numba's module optimisation runs on."""
    if not _numba_link.INSTALLED:
        pytest.skip("not installed on this numba (or FTIK_NUMBA_FULL_OPT is set)")
    names: list[str] = []
    full = _numba_link._optimize

    def spy(library: Any) -> None:
        names.append(library.name.rsplit(".", 1)[-1])
        full(library)

    monkeypatch.setattr(_numba_link, "_optimize", spy)
    return names


def _inner(y: float) -> float:
    """The inner kernel's formula in Python."""
    return math.sqrt(y * y + 1.0) / (y + 3.0)


def _middle(x: float) -> float:
    return sum(_inner(x + k) for k in range(4))


def _reference(x: float) -> float:
    return _middle(x) - _inner(2.0 * x)


def test_an_ftik_kernel_is_optimised_with_its_callees_and_they_not_again(optimised: list[str]) -> None:
    outer, middle, inner = _chain("ftik.toy_chain")
    assert outer(0.7) == _reference(0.7)
    # the middle one links the inner one in: optimised inside outer only; the leaf on its own too
    assert "outer" in optimised and "middle" not in optimised and "inner" in optimised, optimised
    # a callee compiled first inside another kernel and then called from Python still answers
    assert middle(0.7) == _middle(0.7)
    assert inner(0.25) == _inner(0.25)


def test_kernels_of_other_packages_keep_numbas_own_optimisation(optimised: list[str]) -> None:
    outer, _, _ = _chain("user_package.kernels")
    assert outer(0.7) == _reference(0.7)
    assert {"outer", "middle", "inner"} <= set(optimised), optimised
