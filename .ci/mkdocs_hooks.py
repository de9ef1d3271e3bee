"""MkDocs hooks: links from docs/ to files outside it, and the docstrings' Sphinx roles.

Links. A page may link to ``../README.md`` or ``../src/eomotion/core/models.py``: the link
works on the repository's web view, but the site holds docs/ only, so MkDocs would report it as not
found (an error under ``--strict``). Here such a link is checked instead: if its target exists in
the repository it becomes a link to ``repo_url`` (when mkdocs.yml sets one) or its text with the
path in code (``README.md``); if the target does not exist it is left as written, and MkDocs
reports it. Links inside docs/ are MkDocs' own to check.

Roles. The docstrings cross-reference as Sphinx does (``:class:`~eomotion.core.axis.Axis```,
``:func:`check_limits```), which mkdocstrings shows as written (``:class:`` before the code).
On the API pages the role is dropped and, after a ``~``, only the last name kept, as Sphinx
shows it: ``Axis``, ``check_limits``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

_LINK = re.compile(r"(?<!!)\[(?P<text>[^\]\n]+)\]\((?P<target>[^)\s#]+)(?P<anchor>#[^)\s]*)?\)")
_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|data|attr|exc|obj|const|term|ref):"
                   r"<code>(?P<tilde>~?)(?P<name>[^<]+)</code>")
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    docs = Path(config["docs_dir"]).resolve()
    root = Path(config["config_file_path"]).resolve().parent
    here = (docs / page.file.src_path).parent
    repo_url = (config.get("repo_url") or "").rstrip("/")

    def rewrite(m: re.Match[str]) -> str:
        target = m["target"]
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("/"):
            return m[0]
        path = (here / target).resolve()
        if path.is_relative_to(docs) or not path.is_relative_to(root) or not path.exists():
            return m[0]
        rel = path.relative_to(root).as_posix()
        if repo_url:
            return f"[{m['text']}]({repo_url}/blob/HEAD/{rel}{m['anchor'] or ''})"
        return m["text"] if m["text"].strip("`") == rel else f"{m['text']} (`{rel}`)"

    # fenced code is shown as written
    parts, last = [], 0
    for fence in _FENCE.finditer(markdown):
        parts += [_LINK.sub(rewrite, markdown[last:fence.start()]), fence[0]]
        last = fence.end()
    parts.append(_LINK.sub(rewrite, markdown[last:]))
    return "".join(parts)


def on_page_content(html: str, page: Any, config: Any, files: Any) -> str:
    def plain(m: re.Match[str]) -> str:
        name = m["name"].rsplit(".", 1)[-1] if m["tilde"] else m["name"]
        return f"<code>{name}</code>"

    return _ROLE.sub(plain, html)
