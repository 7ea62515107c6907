"""The kernel cache is keyed by what each kernel's module depends on (ftik/_numba_cache.py): an
edit outside those modules recompiles nothing, an edit inside recompiles exactly the kernels
that depend on it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from numba.core.registry import CPUDispatcher

import ftik
from ftik import _numba_cache
from ftik.solvers.exact import dual_newton_kernel

PACKAGE = Path(ftik.__file__).resolve().parent
CACHE_MODULE = Path(_numba_cache.__file__).resolve()


def kernel_modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "nb.njit(" in p.read_text())


def test_ftik_kernels_are_keyed_by_their_module_dependencies() -> None:
    assert _numba_cache.INSTALLED
    locator = dual_newton_kernel._cache._impl.locator  # numba's cache of one ftik kernel
    assert type(locator).__name__.startswith("Ftik")
    stamp = locator.get_source_stamp()
    assert stamp == _numba_cache.kernel_stamp(dual_newton_kernel.py_func.__code__.co_filename)
    assert stamp != _numba_cache.kernel_stamp(str(PACKAGE / "qp.py"))


def test_every_kernel_a_module_can_call_is_in_its_dependencies() -> None:
    """Checked against the running interpreter: every numba kernel bound to a top-level name of
    an ftik module (its own or imported) is defined in a file of that module's dependencies."""
    import ftik.controllers.mink  # noqa: F401  (the modules that `import ftik` leaves out)
    import ftik.physics.kernels  # noqa: F401

    checked = 0
    for name, module in list(sys.modules.items()):
        if not (name == "ftik" or name.startswith("ftik.")) or getattr(module, "__file__", None) is None:
            continue
        deps = set(_numba_cache.dependencies(Path(module.__file__)))
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher):
                assert Path(value.py_func.__code__.co_filename).resolve() in deps, (name, value)
                checked += 1
    assert checked > 100


def test_no_kernel_depends_on_the_cli_plots_or_tests() -> None:
    modules = kernel_modules()
    assert len(modules) > 15
    for module in modules:
        deps = {d.relative_to(PACKAGE).as_posix() for d in _numba_cache.dependencies(module)}
        assert not any(d.startswith("tools/") for d in deps), (module, deps)
        assert "__init__.py" not in deps and "scenarios.py" not in deps
    stages = {d.relative_to(PACKAGE).as_posix() for d in _numba_cache.dependencies(PACKAGE / "solvers/tick/stages.py")}
    assert {"qp.py", "layout.py", "solvers/tick/layouts.py", "solvers/tick/stages.py"} <= stages


def write_tree(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))


def test_dependencies_follow_the_module_level_imports(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    write_tree(pkg, {
        "__init__.py": "from . import a, e\n",
        "a.py": "from .b import f\nfrom . import c\nimport pkg.sub.d as d\n\ndef g():\n    from . import e\n",
        "b.py": "try:\n    from .sub import x\nexcept ImportError:\n    x = None\nf = 1\n",
        "c.py": "import numpy\nfrom .. import nothing_above\n",
        "sub/__init__.py": "if True:\n    from .d import x\n",
        "sub/d.py": "x = 2\n",
        "e.py": "from .a import f\n",
    })  # fmt: skip

    def deps(name: str) -> set[str]:
        return {p.relative_to(pkg).as_posix() for p in _numba_cache.dependencies(pkg / name, pkg)}

    assert deps("a.py") == {"a.py", "b.py", "c.py", "sub/__init__.py", "sub/d.py"}  # not e.py (a function's import)
    assert deps("sub/d.py") == {"sub/d.py"}
    assert deps("e.py") == deps("a.py") | {"e.py"}  # transitively
    assert deps("__init__.py") == deps("e.py") | {"__init__.py"}  # cycles end

    before = _numba_cache.module_stamp(pkg / "a.py", "1.0", pkg)
    assert _numba_cache.module_stamp(pkg / "a.py", "1.1", pkg) != before  # another version
    (pkg / "e.py").write_text("from .a import f\n# an edit outside a's dependencies\n")
    st = (pkg / "b.py").stat()
    os.utime(pkg / "b.py", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # touched, not changed
    assert _numba_cache.module_stamp(pkg / "a.py", "1.0", pkg) == before
    (pkg / "sub/d.py").write_text("x = 3\n")  # an edit inside
    assert _numba_cache.module_stamp(pkg / "a.py", "1.0", pkg) != before


def test_the_stamp_is_computed_when_numba_needs_it() -> None:
    calls: list[str] = []

    def compute(arg: str) -> str:
        calls.append(arg)
        return "key " + arg

    import pickle

    stamp = _numba_cache.LazyStamp(compute, "a.py")
    assert calls == []
    assert stamp == "key a.py" and "key a.py" == stamp and not stamp != "key a.py" and stamp != "key b.py"
    assert pickle.loads(pickle.dumps(stamp)) == "key a.py" and type(pickle.loads(pickle.dumps(stamp))) is str
    assert calls == ["a.py"]


#: A package of three kernel modules: k1 calls helper's kernel, k2 stands alone; other.py is
#: plain Python that k1 imports nothing from.
KERNELS = {
    "__init__.py": "",
    "helper.py": "import numba as nb\nSCALE = 2.0\n\n@nb.njit(cache=True)\ndef scaled(x):\n    return SCALE * x\n",
    "k1.py": "import numba as nb\nfrom .helper import scaled\n\n"
             "@nb.njit(cache=True)\ndef one(x):\n    return scaled(x) + 1.0\n",
    "k2.py": "import numba as nb\n\n@nb.njit(cache=True)\ndef two(x):\n    return x - 1.0\n",
    "other.py": "def plain():\n    return 0\n",
}

DRIVER = """
import importlib.util, json, sys
from pathlib import Path
root = Path(sys.argv[1]) / "pkg"
spec = importlib.util.spec_from_file_location("ftik_numba_cache", sys.argv[2])
cache = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cache)
if sys.argv[3] == "ftik":
    assert cache.install(root, lambda f: cache.module_stamp(Path(f), "test", root))
sys.path.insert(0, str(root.parent))
from pkg.k1 import one
from pkg.k2 import two
from pkg.helper import scaled
values = [one(1.0), two(1.0)]
misses = {d.__name__: sum(d.stats.cache_misses.values()) for d in (one, two, scaled)}
print(json.dumps({"values": values, "compiled": sorted(k for k, v in misses.items() if v)}))
"""


def run_driver(tmp_path: Path, key: str) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / f"cache-{key}")
    res = subprocess.run([sys.executable, "-c", DRIVER, str(tmp_path), str(CACHE_MODULE), key],
                         capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    out: dict[str, object] = json.loads(res.stdout.strip().splitlines()[-1])
    return out


def test_numba_recompiles_exactly_what_depends_on_an_edit(tmp_path: Path) -> None:
    write_tree(tmp_path / "pkg", KERNELS)
    assert run_driver(tmp_path, "ftik") == {"values": [3.0, 0.0], "compiled": ["one", "scaled", "two"]}
    assert run_driver(tmp_path, "ftik")["compiled"] == []  # all loaded
    (tmp_path / "pkg/other.py").write_text(KERNELS["other.py"] + "# an edit outside the kernels' modules\n")
    assert run_driver(tmp_path, "ftik")["compiled"] == []
    (tmp_path / "pkg/helper.py").write_text(KERNELS["helper.py"].replace("SCALE = 2.0", "SCALE = 3.0"))
    # k1 calls the edited helper: both recompile, k2 is loaded; k1 sees the new constant
    assert run_driver(tmp_path, "ftik") == {"values": [4.0, 0.0], "compiled": ["one", "scaled"]}



#: Waits for a start signal (a file), then runs the kernels: two of these started together on
#: one empty cache compile at the same moment.
TOGETHER = DRIVER.replace(
    "from pkg.k1 import one\n",
    "import time\nfrom pkg.k1 import one\nwhile not (root.parent / 'go').exists():\n    time.sleep(0.005)\n",
)


def test_processes_on_one_empty_cache_compile_each_kernel_once(tmp_path: Path) -> None:
    write_tree(tmp_path / "pkg", KERNELS)
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    procs = [subprocess.Popen([sys.executable, "-c", TOGETHER, str(tmp_path), str(CACHE_MODULE), "ftik"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for _ in range(2)]  # fmt: skip
    import time

    time.sleep(3.0)  # both imported numba and the kernels' modules
    (tmp_path / "go").touch()
    results = []
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        results.append(json.loads(out.strip().splitlines()[-1]))
    assert all(r["values"] == [3.0, 0.0] for r in results)
    compiled = sorted(k for r in results for k in r["compiled"])  # type: ignore[attr-defined]
    assert compiled == ["one", "scaled", "two"]  # each once, in one process or the other
