"""ftik's kernels are cached under a key of the whole package, so an edit to any file (a callee
in another module) recompiles them instead of running stale machine code."""

from __future__ import annotations

import os
from pathlib import Path

from ftik import _numba_cache
from ftik.solvers.exact import dual_newton_kernel


def test_the_package_key_serves_ftik_kernels() -> None:
    assert _numba_cache.INSTALLED
    locator = dual_newton_kernel._cache._impl.locator  # numba's cache of one ftik kernel
    assert type(locator).__name__.startswith("Ftik")
    assert locator.get_source_stamp() == _numba_cache.package_stamp()


def test_the_key_changes_with_any_file_and_the_version(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    for name in ("a.py", "sub/b.py"):
        (tmp_path / name).write_text("x = 1\n")
    first = _numba_cache.tree_stamp(tmp_path, "1.0")
    assert _numba_cache.tree_stamp(tmp_path, "1.0") == first
    assert _numba_cache.tree_stamp(tmp_path, "1.1") != first
    st = (tmp_path / "sub/b.py").stat()
    os.utime(tmp_path / "sub/b.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # an edit in another file
    assert _numba_cache.tree_stamp(tmp_path, "1.0") != first
    (tmp_path / "notes.txt").write_text("not source")
    assert _numba_cache.tree_stamp(tmp_path, "1.0") == _numba_cache.tree_stamp(tmp_path, "1.0")
