"""An HTML page's defects, found by parsing it: literal Markdown, ragged tables, headings twice."""

from __future__ import annotations

import re
from html.parser import HTMLParser

MARKDOWN_LEFTOVERS = re.compile(r"(^|\s)#{1,6} |\*\*\S|\|---|^\s*\|.*\|\s*$", re.M)


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.texts: list[tuple[str, str]] = []  # (enclosing tag, text)
        self.tables: list[list[int]] = []  # cells per row
        self.headings: list[str] = []
        self._heading: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list) -> None:
        if tag in ("img", "meta", "br", "hr", "source"):
            return
        self.stack.append(tag)
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append(0)
        elif tag in ("td", "th"):
            self.tables[-1][-1] += 1
        elif tag in ("h1", "h2", "h3"):
            self._heading = []

    def handle_endtag(self, tag: str) -> None:
        if tag in ("h1", "h2", "h3") and self._heading is not None:
            self.headings.append("".join(self._heading).strip())
            self._heading = None
        while self.stack:
            if self.stack.pop() == tag:
                break

    def handle_data(self, data: str) -> None:
        if self._heading is not None:
            self._heading.append(data)
        inside = self.stack[-1] if self.stack else ""
        if data.strip():
            self.texts.append((inside, data))


def defects(page: str) -> list[str]:
    """What is wrong with ``page``: Markdown left as text (outside ``pre``/``code``),
    table rows whose cell count differs from the header's, headings given twice."""
    p = _Page()
    p.feed(page)
    out = []
    for tag, text in p.texts:
        if tag in ("pre", "code", "style", "script", "title"):
            continue
        m = MARKDOWN_LEFTOVERS.search(text)
        if m:
            out.append(f"literal Markdown in <{tag}>: {text.strip()[:80]!r}")
    for k, rows in enumerate(p.tables):
        if rows and any(n != rows[0] for n in rows):
            out.append(f"table {k}: rows of {sorted(set(rows))} cells, header {rows[0]}")
    seen: set[str] = set()
    for h in p.headings:
        if h in seen:
            out.append(f"heading given twice: {h!r}")
        seen.add(h)
    return out
