"""numba's whole-module optimisation once per kernel Python calls, not once per kernel it calls.

numba compiles every njit function into a code library of its own, and finalising a library
links in the libraries of everything the function calls and runs LLVM's module optimisation
pipeline (twice: a cheap pass for reference-count pruning, then the full one) over the whole
linked module. A kernel deep in the tick (the dual Newton solve, say) is thereby optimised again
inside each kernel on its way up to the tick's entry: the tick's compile spent most of its LLVM
time re-optimising the same callees (``python benchmarks/compile_profile.py``, each kernel's
own LLVM time).

Here a library finalised while another of ftik's kernels is being compiled skips that module
optimisation if it links in the library of another ftik kernel compiled in this process (a
leaf's module is its own code, cheap to optimise, and stays optimised for a call from Python),
unless it is the outermost kernel of the compile (the one Python called, or compiled
explicitly): its functions keep the per-function optimisation numba runs when the code is
added, and the kernel that links them in optimises them with its own code (inlined, across
calls), as before. So an entry's machine code is optimised over the same whole closure as
before; what changes is that the callees' own, intermediate libraries are not optimised on
their own. LLVM does not change floating-point results without fast-math (which ftik never
enables), so the entries compute bit for bit what they did. A kernel that calls other kernels,
was first compiled as a callee and is later called from Python runs its per-function-optimised
code (slower, never different); the kernels Python calls on a hot path (the controller ticks,
the checked solves, the observer's update, ``build_qp``'s) are entries, compiled by Python's
call.

Only ftik's kernels are affected: a library finalised while a kernel of another package is the
innermost compile, or a helper numba compiles for a kernel, is optimised as numba does. With a
numba version whose internals differ nothing is installed (numba's own behaviour);
``FTIK_NUMBA_FULL_OPT=1`` turns it off.
"""

from __future__ import annotations

import os
from typing import Any

#: The dispatchers being compiled, outermost first: ``(qualified name, an ftik kernel)``.
#: A compile holds numba's global compiler lock (taken before the stack is pushed), so one stack
#: serves every thread.
_COMPILING: list[tuple[str, bool]] = []
#: numba's own ``CPUCodeLibrary._optimize_final_module`` (set by :func:`install`).
_optimize: Any = None


def _ours(dispatcher: Any) -> tuple[str, bool]:
    func = getattr(dispatcher, "py_func", None)
    module = getattr(func, "__module__", "") or ""
    return getattr(func, "__qualname__", ""), module == "ftik" or module.startswith("ftik.")


def install() -> bool:
    """Wrap numba's ``Dispatcher.compile`` (to know which kernel a library belongs to) and
    ``CPUCodeLibrary._optimize_final_module`` (module doc); whether it could."""
    if os.environ.get("FTIK_NUMBA_FULL_OPT"):
        return False
    try:
        from numba.core import codegen, dispatcher
        from numba.core.compiler_lock import global_compiler_lock
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    library = getattr(codegen, "CPUCodeLibrary", None)
    disp = getattr(dispatcher, "Dispatcher", None)
    if not callable(getattr(library, "_optimize_final_module", None)) or not callable(getattr(disp, "compile", None)):
        return False
    if getattr(library, "_ftik_linked", False):
        return True
    global _optimize
    _optimize = optimize = library._optimize_final_module  # type: ignore[union-attr]
    compile_ = disp.compile  # type: ignore[union-attr]

    def compile(self: Any, *args: Any, **kwargs: Any) -> Any:
        with global_compiler_lock:  # (re-entrant) before the stack: another thread may be compiling
            _COMPILING.append(_ours(self))
            try:
                return compile_(self, *args, **kwargs)
            finally:
                _COMPILING.pop()

    def _optimize_final_module(self: Any) -> None:
        if _COMPILING:
            name, ours = _COMPILING[-1]
            own = ours and self.name == name
            if own:
                self._ftik_kernel = True
            if (
                ours
                and not (own and len(_COMPILING) == 1)
                and any(getattr(lib, "_ftik_kernel", False) for lib in getattr(self, "_linking_libraries", ()))
            ):
                return  # it calls kernels: linked into the kernel that calls it, and optimised there
        _optimize(self)

    compile.__wrapped__ = compile_  # type: ignore[attr-defined]
    _optimize_final_module.__wrapped__ = optimize  # type: ignore[attr-defined]
    disp.compile = compile  # type: ignore[union-attr]
    library._optimize_final_module = _optimize_final_module  # type: ignore[union-attr]
    library._ftik_linked = True  # type: ignore[union-attr]
    return True


INSTALLED = install()
"""Whether ftik's callees skip numba's per-library module optimisation (module doc)."""
