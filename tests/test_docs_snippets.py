"""Every Python block of the docs' Markdown pages runs as written (one namespace per page, in a
scratch directory), so the tutorial and the how-tos cannot rot. The Sphinx build itself
(``sphinx-build -W``, in .ci/run beside the tests) executes the examples."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"
PAGES = sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)


def blocks(page: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)


def test_docs_have_python_examples() -> None:
    assert sum(len(blocks(p)) for p in PAGES) >= 8


@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p)], ids=lambda p: str(p.relative_to(DOCS)))
def test_docs_page_runs(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__docs__"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a how-to may show an InfeasibleTicksWarning on purpose
        for i, code in enumerate(blocks(page)):
            exec(compile(code, f"{page.relative_to(DOCS)} block {i}", "exec", dont_inherit=True), namespace)
