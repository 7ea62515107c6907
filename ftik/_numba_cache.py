"""numba's on-disk cache of ftik's kernels, keyed by what each kernel depends on.

numba keys a cached kernel by its own source file only: editing a function it calls in another
file (a stage of the tick, the fallback) leaves the cached machine code stale, and the kernel
silently runs the old callee. Here the key of every kernel defined in an ftik module ``M`` is
the package's version and a digest of the contents of ``M`` and of every ftik module ``M``
imports, transitively (:func:`dependencies`): what a compiled kernel can reach (the kernels it
calls, the global constants numba freezes into it) is a top-level name of its module, bound by
an import of one of those modules. So an edit outside that set (the CLI, the plots, a test, a
module no kernel's module imports) recompiles nothing, and an edit inside it recompiles exactly
the kernels of the modules whose set holds the edited file (a numba cache file whose key no
longer matches is overwritten). Kernels of other packages keep numba's own key.

The imports are read from the source (:mod:`ast`), at module level and inside module-level
``if``/``try``/``with`` blocks, not inside functions or classes (a function's own import runs
in Python, never inside a kernel). ``from P import name`` counts the submodule ``P.name`` where there
is one, else ``P`` (``name`` is then one of ``P``'s names); importing ``a.b.c`` does not count the ``__init__`` of the
packages ``a`` and ``a.b`` (run on import, but no kernel reaches their code through ``c``'s
names).

One compile per kernel across processes. Processes that start on an empty cache together (the
test suite's workers, a campaign's, a docs build beside them) would each compile the same
kernels at once, and all but one of those compiles is thrown away. So a process that misses a
kernel in the cache takes a lock file beside the kernel's cache entry (one per kernel and
signature, :mod:`filelock`) before it compiles, and looks in the cache again once it has the
lock: a process that waited loads what the first one saved. The lock is held from the miss to
the save (or to the end of a compile that failed); kernels compiled inside a compile take their
own locks, in the call graph's order, so two processes never wait on each other. A lock not
obtained within :data:`LOCK_TIMEOUT` seconds is given up on and the kernel compiled anyway.

Installed once at ``import ftik``, before any kernel is defined; with numba versions whose
cache internals differ, numba's default key applies (and the README's development notes say
how to clear the cache). ``FTIK_NUMBA_DEFAULT_CACHE=1`` keeps numba's own key and no locks.
"""

from __future__ import annotations

import ast
import hashlib
import os
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

_PACKAGE = Path(__file__).resolve().parent

#: Seconds a process waits for another one's compile of the same kernel before compiling it too.
LOCK_TIMEOUT = 900.0


def _module_file(root: Path, parts: tuple[str, ...]) -> Path | None:
    """The file of the module ``parts`` (relative to the package at ``root``), if there is one."""
    base = root.joinpath(*parts)
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _top_level(body: list[ast.stmt]) -> list[ast.Import | ast.ImportFrom]:
    """The import statements of a module body, also inside its ``if``/``try``/``with`` blocks."""
    found: list[ast.Import | ast.ImportFrom] = []
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            for block in ("body", "orelse", "finalbody"):
                found.extend(_top_level(getattr(node, block, [])))
            for handler in getattr(node, "handlers", []):
                found.extend(_top_level(handler.body))
    return found


@cache
def _imports(path: Path, root: Path, package: str, mtime_ns: int, size: int) -> tuple[Path, ...]:
    """The files of the modules of the package ``package`` (at ``root``) that ``path`` imports
    at module level (memoised per file version: ``mtime_ns``, ``size``)."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    rel = path.relative_to(root).with_suffix("").parts
    here = rel[:-1]  # the package ``path`` belongs to (for ``a/__init__.py``, ``a`` itself)
    found: list[Path] = []

    def add(parts: tuple[str, ...]) -> bool:
        hit = _module_file(root, parts)
        if hit is not None:
            found.append(hit)
        return hit is not None

    for node in _top_level(tree.body):
        if isinstance(node, ast.Import):
            for alias in node.names:
                name = alias.name.split(".")
                if name[0] == package:
                    add(tuple(name[1:]))
            continue
        if node.level:  # relative: ``level`` dots climb from the module's own package
            if node.level - 1 > len(here):
                continue
            anchor = here[: len(here) - (node.level - 1)]
            mod = anchor + (tuple(node.module.split(".")) if node.module else ())
        else:
            name = (node.module or "").split(".")
            if name[0] != package:
                continue
            mod = tuple(name[1:])
        for alias in node.names:  # ``from P import sub``: the submodule sub of P, else P's name
            if alias.name == "*" or not add(mod + (alias.name,)):
                add(mod)
    return tuple(dict.fromkeys(found))


def dependencies(path: Path, root: Path = _PACKAGE) -> list[Path]:
    """``path`` and every module of the package at ``root`` it imports, transitively (module
    doc), sorted."""
    package = root.name
    seen: set[Path] = set()
    todo = [path.resolve()]
    while todo:
        file = todo.pop()
        if file in seen:
            continue
        seen.add(file)
        st = file.stat()
        todo.extend(_imports(file, root, package, st.st_mtime_ns, st.st_size))
    return sorted(seen)


@cache
def _content(path: Path, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def module_stamp(path: Path, version: str, root: Path = _PACKAGE) -> str:
    """The cache key of the kernels defined in ``path``: ``version`` and a digest of the
    contents (not the times) of :func:`dependencies`."""
    digest = hashlib.sha256(version.encode())
    for dep in dependencies(path, root):
        st = dep.stat()
        digest.update(f"{dep.relative_to(root).as_posix()}:{_content(dep, st.st_mtime_ns, st.st_size)};".encode())
    return f"{version} {digest.hexdigest()}"


@lru_cache(maxsize=1)
def package_version() -> str:
    """The installed ftik's version (``"source"`` for a source tree that is not installed)."""
    try:
        from importlib.metadata import version

        return version("ftik")
    except Exception:  # noqa: BLE001 - a source tree that is not installed
        return "source"


def kernel_stamp(py_file: str) -> str:
    """The key of the ftik kernels defined in ``py_file``: :func:`module_stamp` of it."""
    return "ftik " + module_stamp(Path(py_file), package_version())


class LazyStamp:
    """A kernel's key, computed the first time numba compares or saves it rather than when the
    kernel is defined: importing ftik reads no source, and a process that runs no kernel of a
    module never reads that module's imports. numba compares it with the key in its index
    (``==``, ``!=``) and pickles it with the index, as the string."""

    __slots__ = ("_compute", "_arg", "_value")

    def __init__(self, compute: Any, arg: str) -> None:
        self._compute, self._arg = compute, arg
        self._value: str | None = None

    @property
    def value(self) -> str:
        if self._value is None:
            self._value = str(self._compute(self._arg))
        return self._value

    def __eq__(self, other: object) -> bool:
        return self.value == (other.value if isinstance(other, LazyStamp) else other)

    def __ne__(self, other: object) -> bool:
        return not self == other

    def __hash__(self) -> int:
        return hash(self.value)

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        return str, (self.value,)

    def __repr__(self) -> str:
        return repr(self.value)


def _inside(py_file: str, root: Path) -> bool:
    try:
        return Path(py_file).resolve().is_relative_to(root)
    except (OSError, ValueError):
        return False


def keyed(base: Any, root: Path = _PACKAGE, stamp: Any = None) -> Any:
    """A subclass of numba's locator ``base`` that serves only the files under ``root``, each
    keyed by ``stamp(py_file)`` (default :func:`kernel_stamp`)."""
    key = stamp or kernel_stamp

    class DependencyKeyed(base):
        def get_source_stamp(self) -> LazyStamp:
            return LazyStamp(key, self._py_file)

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if not _inside(py_file, root):
                return None
            return super().from_function(py_func, py_file)

    DependencyKeyed.__name__ = DependencyKeyed.__qualname__ = f"Ftik{base.__name__.lstrip('_')}"
    return DependencyKeyed


def _lock_file(cache: Any, sig: Any) -> Path:
    """The lock file of one kernel's compile for one signature, beside its cache entry."""
    digest = hashlib.sha256(str(sig).encode()).hexdigest()[:16]
    return Path(cache.cache_path) / f"{cache._impl.filename_base}.{digest}.lock"


#: The locks this process holds, by (cache object, signature), from a miss to the save.
_HELD: dict[tuple[int, str], Any] = {}


def _release(cache: Any, sig: Any) -> None:
    lock = _HELD.pop((id(cache), str(sig)), None)
    if lock is not None:
        lock.release()


def _locking(cache_class: Any) -> None:
    """Wrap ``cache_class``'s load and save of an overload with the compile lock (module doc),
    for the kernels of the packages :func:`install` serves (their locator is one of ours)."""
    if getattr(cache_class, "_ftik_locking", False):
        return
    load, save = cache_class.load_overload, cache_class.save_overload

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        data = load(self, sig, target_context)
        if data is not None or getattr(type(self._impl.locator), "_ftik_root", None) is None:
            return data
        try:
            Path(self.cache_path).mkdir(parents=True, exist_ok=True)
            lock = FileLock(str(_lock_file(self, sig)), timeout=LOCK_TIMEOUT)
            lock.acquire()
        except (OSError, Timeout):  # an unwritable cache, or a stuck process: compile unlocked
            return None
        try:
            data = load(self, sig, target_context)  # saved by the process we waited for?
        except BaseException:
            lock.release()
            raise
        if data is not None:
            lock.release()
            return data
        _HELD[id(self), str(sig)] = lock
        return None

    def save_overload(self: Any, sig: Any, data: Any) -> Any:
        try:
            return save(self, sig, data)
        finally:
            _release(self, sig)

    cache_class.load_overload, cache_class.save_overload = load_overload, save_overload
    cache_class._ftik_locking = True

    from numba.core import event

    class _Failed(event.Listener):  # a compile that raised is never saved: release its lock
        def on_start(self, ev: Any) -> None:
            pass

        def on_end(self, ev: Any) -> None:
            # numba's own Event.is_failed reads the other way round (numba 0.59-0.61): its field
            if getattr(ev, "_exc_details", None) is not None:
                disp = ev.data.get("dispatcher")
                cache = getattr(disp, "_cache", None)
                for key in [k for k in _HELD if k[0] == id(cache)]:
                    _HELD.pop(key).release()

    event.register("numba:compile", _Failed())


def install(root: Path = _PACKAGE, stamp: Any = None) -> bool:
    """Put the dependency-keyed locators (:func:`keyed`) for the package at ``root`` in front of
    numba's own (once per root); whether it could."""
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
    if any(getattr(c, "_ftik_root", None) == root for c in impl._locator_classes):
        return True
    locators = [keyed(b, root, stamp) for b in bases]
    for cls in locators:
        cls._ftik_root = root
    impl._locator_classes[0:0] = locators
    function_cache = getattr(caching, "FunctionCache", None)
    if function_cache is not None and callable(getattr(function_cache, "load_overload", None)):
        _locking(function_cache)
    return True


INSTALLED = install()
"""ftik's kernels are cached under a key of their module's dependencies, so an edit to a callee
in another module recompiles its callers instead of running stale machine code, and an edit
elsewhere recompiles nothing."""
