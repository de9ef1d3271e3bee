"""docs/extending.md runs: every ```python block of each section, in order, in a scratch folder.

The page's examples are what a user copies to add a generator or a model; run here, they
cannot go stale. The blocks of one ``## `` section share a namespace (a later block may use
what an earlier one defined); each section starts afresh.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parent.parent / "docs" / "extending.md"
_FENCE = re.compile(r"^```python\n(.*?)^```$", re.MULTILINE | re.DOTALL)


def sections(text: str) -> dict[str, list[tuple[int, str]]]:
    """The ``## `` sections of ``text``: title -> [(first line of a block, its code)]."""
    out: dict[str, list[tuple[int, str]]] = {}
    starts = [(m.start(), m) for m in re.finditer(r"^## (.+)$", text, re.MULTILINE)]
    for i, (pos, head) in enumerate(starts):
        end = starts[i + 1][0] if i + 1 < len(starts) else len(text)
        out[head[1].strip()] = [(text.count("\n", 0, f.start(1)) + 1, f[1])
                                for f in _FENCE.finditer(text, pos, end)]
    return out


SECTIONS = sections(DOC.read_text(encoding="utf-8"))


def test_each_section_has_an_example_that_checks_something() -> None:
    assert set(SECTIONS) >= {"Adding a generator", "Adding a model"}
    for title, blocks in SECTIONS.items():
        assert blocks, f"section {title!r} of {DOC.name} has no python block"
        assert any("assert" in code for _, code in blocks), (
            f"section {title!r} of {DOC.name}: no block checks anything")


def test_a_failing_block_fails(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the runner below must report a block that fails, not swallow it
    text = "## A\n\n```python\nx = 1\n```\n\n```python\nassert x == 2, 'x is 1'\n```\n"
    monkeypatch.chdir(tmp_path)
    with pytest.raises(AssertionError, match="x is 1") as info:
        run_section(sections(text)["A"], "inline")
    assert info.traceback[-1].lineno + 1 == 8  # the doc's line of the failing assert


def run_section(blocks: list[tuple[int, str]], where: str) -> None:
    namespace: dict[str, object] = {"__name__": "__extending__"}
    for line, code in blocks:
        # compiled with the doc's line numbers: a traceback points at the doc's line
        exec(compile("\n" * (line - 1) + code, where, "exec"), namespace)


@pytest.mark.parametrize("title", sorted(SECTIONS))
def test_section_runs(title: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from eomotion.generators import registry

    monkeypatch.chdir(tmp_path)
    before = set(registry.names(plugins=False))
    try:
        run_section(SECTIONS[title], str(DOC))
    finally:  # the page's generators leave the table as they found it (for the other tests)
        for name in set(registry.names(plugins=False)) - before:
            registry.unregister(name)
