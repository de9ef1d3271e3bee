"""The API reference covers the package: every subpackage has its page in mkdocs.yml's nav.

The build itself (``mkdocs build --strict``, the extra ``[docs]``) runs in ``.ci/run``; this
test needs no MkDocs, so that a subpackage added without its page fails the default run.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "src" / "eomotion"
NOT_IN_REFERENCE = {"cli"}
"""Subpackages without an API page: the command line is documented by ``eomotion --help`` and
the README, and holds no API of its own."""


def subpackages() -> list[str]:
    return sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py"))


def test_every_subpackage_has_an_api_page_in_the_nav() -> None:
    config = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for name in set(subpackages()) - NOT_IN_REFERENCE:
        page = ROOT / "docs" / "api" / f"{name}.md"
        assert page.is_file(), f"no API page docs/api/{name}.md for eomotion.{name}"
        assert f"::: eomotion.{name}" in page.read_text(encoding="utf-8"), (
            f"docs/api/{name}.md does not render eomotion.{name}")
        assert re.search(rf"^\s+- {re.escape(name)}: api/{re.escape(name)}\.md$", config,
                         re.MULTILINE), f"mkdocs.yml's nav lacks api/{name}.md"


def test_every_doc_page_is_in_the_nav() -> None:
    config = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert re.search(rf": {re.escape(page.name)}$", config, re.MULTILINE), (
            f"mkdocs.yml's nav lacks {page.name}")
