"""numba's on-disk cache of ftik's kernels, keyed by the whole package.

numba keys a cached kernel by its own source file only: editing a function it calls in another
file (a stage of the tick, the fallback) leaves the cached machine code stale, and the kernel
silently runs the old callee. ftik's kernels call across files, so here the key of every ftik
kernel is the package's version and the size and modification time of every ``.py`` file of
the package: any edit, or another installed version, recompiles them (a numba cache file whose
key no longer matches is overwritten). Kernels of other packages keep numba's own key.

Installed once at ``import ftik``, before any kernel is defined; with numba versions whose
cache internals differ, numba's default key applies (and the README's development notes say
how to clear the cache).
"""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

_PACKAGE = Path(__file__).resolve().parent


def tree_stamp(root: Path, version: str) -> str:
    """``version`` and a digest of the size and modification time of every ``.py`` file under
    ``root``."""
    digest = hashlib.sha1(version.encode())
    for path in sorted(root.rglob("*.py")):
        st = path.stat()
        digest.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return f"{version} {digest.hexdigest()}"


@lru_cache(maxsize=1)
def package_stamp() -> str:
    """The key of every ftik kernel: :func:`tree_stamp` of the installed package."""
    try:
        from importlib.metadata import version

        ver = version("ftik")
    except Exception:  # noqa: BLE001 - a source tree that is not installed
        ver = "source"
    return "ftik " + tree_stamp(_PACKAGE, ver)


def _inside(py_file: str) -> bool:
    try:
        return Path(py_file).resolve().is_relative_to(_PACKAGE)
    except (OSError, ValueError):
        return False


def _keyed(base: Any) -> Any:
    """A subclass of numba's locator ``base`` that serves only ftik's files, keyed by
    :func:`package_stamp`."""

    class PackageKeyed(base):
        def get_source_stamp(self) -> str:
            return package_stamp()

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if not _inside(py_file):
                return None
            return super().from_function(py_func, py_file)

    PackageKeyed.__name__ = PackageKeyed.__qualname__ = f"Ftik{base.__name__.lstrip('_')}"
    return PackageKeyed


def install() -> bool:
    """Put the package-keyed locators in front of numba's own (once); whether it could."""
    if os.environ.get("FTIK_NUMBA_DEFAULT_CACHE"):
        return False
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    names = ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")
    bases = [getattr(caching, n, None) or getattr(caching, "_" + n, None) for n in names]
    if impl is None or any(b is None for b in bases) or not isinstance(getattr(impl, "_locator_classes", None), list):
        return False
    if any(getattr(c, "__name__", "").startswith("Ftik") for c in impl._locator_classes):
        return True
    impl._locator_classes[0:0] = [_keyed(b) for b in bases]
    return True


INSTALLED = install()
