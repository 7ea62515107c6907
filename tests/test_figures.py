"""The exact figures the docs quote (errors, tick counts; not timings) still come out of their
scripts: a short run of each (benchmarks/regenerate.py's checks) against the committed
benchmarks/figures.json. A change that moves them fails here until `python
benchmarks/regenerate.py` has regenerated the tables and the file together."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import benchmark_module

ROOT = Path(__file__).resolve().parent.parent
regenerate = benchmark_module("regenerate")


def same(a: Any, b: Any) -> bool:
    """Equal, floats to 1e-6 relative (the pages print three digits; a different CPU's rounding
    may move the last bits of a float, not a count or a set)."""
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-300) or (math.isnan(a) and math.isnan(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return bool(a == b)


@pytest.mark.parametrize("figure", [f for f in regenerate.FIGURES if f.check is not None], ids=lambda f: f.name)
def test_committed_figures_match_a_short_run(figure: Any) -> None:
    committed = json.loads(regenerate.CHECKS.read_text())[figure.name]
    now = figure.check()
    assert len(now) == len(committed)
    for row, old in zip(now, committed):
        assert same(row, old), f"{figure.name}: {row} != committed {old}; run python benchmarks/regenerate.py"


def test_every_figure_has_its_block_and_command() -> None:
    for figure in regenerate.FIGURES:
        script = figure.command.split()[1]
        assert (ROOT / script).is_file(), script
        if figure.block is None:
            continue
        for page in figure.pages:
            text = (ROOT / page).read_text()
            assert f"<!-- figures: {figure.name} -->" in text and f"<!-- /figures: {figure.name} -->" in text, page
            block = text.split(f"<!-- figures: {figure.name} -->")[1].split("<!-- /figures")[0]
            assert f"From `{figure.command}`" in block, page


def test_every_unregenerated_figure_names_its_page_and_script() -> None:
    for pages, what, command in regenerate.NOT_REGENERATED:
        for page in pages.split(", "):
            assert (ROOT / page).is_file(), (page, what)
        if command is not None:
            assert (ROOT / command.split()[1]).is_file(), (what, command)


def test_hostile_markdown_counts_every_case_once() -> None:
    hostile = benchmark_module("hostile_input")
    a, b = hostile.Tally(), hostile.Tally()
    for outcome, flags, seconds in [("optimal", (), 1e-3), ("failed", (), 2e-3), ("invalid", ("unnamed",), 5e-4)]:
        a.add(outcome, flags, seconds, "note")
    b.add("crash", ("nan", "printed"), 4e-3)
    lines = hostile.markdown({"a": a, "b": b})
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]
    assert cells[0] == ["a", "3", "1", "0", "0", "1", "0", "1", "0", "unnamed 1", "2.00"]
    assert cells[1] == ["b", "1", "0", "0", "0", "0", "0", "0", "1", "nan 1, printed 1", "4.00"]
    assert cells[2][:9] == ["**total**", "4", "1", "0", "0", "1", "0", "1", "1"]
    assert cells[2][9] == "nan 1, printed 1, unnamed 1"
    assert a.failures == ["note"]
