"""A page of blocks, written as Markdown beside its figures and as one self-contained HTML file.

Every report of the project (the experiments', a run's) is a list of
:data:`Block` s: headings, paragraphs, Markdown text (the tables the
experiments write), tables, figures, videos, configuration listings and
banners. :func:`to_markdown` writes them as a Markdown file whose figures are
copied beside it; :func:`to_html` as one HTML page with every figure and video
embedded, so that the page can be mailed or archived on its own. Markdown is
rendered by markdown-it-py (CommonMark with GitHub's tables), so a heading,
an escaped ``\\|`` or emphasis inside a table cell renders as it does on
GitHub. :func:`cell` escapes text for a table cell.
"""

from __future__ import annotations

import base64
import html
from functools import cache
from pathlib import Path
from typing import Any

from markdown_it import MarkdownIt

from zmpgait.io.safefs import copy_file

Block = tuple[str, Any]
"""One piece of a page: ``(kind, content)``. Kinds: ``h1``/``h2`` (a heading,
text), ``p`` (a paragraph, Markdown inline), ``md`` (Markdown text; its headings
are put one level under the page's ``h2``), ``table`` (a list of rows of cell
texts, the first the header), ``img`` (a PNG path), ``video`` (``(mp4 path,
caption)``), ``code`` (``(summary, text)``: a folded listing) and ``banner`` (a
warning shown at the top, Markdown inline)."""

KINDS = ("h1", "h2", "p", "md", "table", "img", "video", "code", "banner")

STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
         "line-height:1.4}img,video{max-width:100%}table{border-collapse:collapse;margin:1em 0}"
         "td,th{border:1px solid #bbb;padding:4px 8px;vertical-align:top}th{background:#eee}"
         "figure{margin:1em 0}.banner{background:#fff3cd;border:1px solid #e0b000;"
         "padding:0.6em 1em;margin:1em 0;font-weight:bold}pre{background:#f6f6f6;"
         "padding:0.6em;overflow-x:auto}")


@cache
def _md() -> MarkdownIt:
    return MarkdownIt("commonmark", {"html": False}).enable("table")


def cell(text: object) -> str:
    """``text`` made safe for one cell of a Markdown table (``|`` escaped, one line)."""
    return str(text).replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def md_table(rows: list[list[str]]) -> str:
    """A Markdown table of ``rows`` (the first is the header), every cell escaped."""
    head, *body = rows
    lines = ["| " + " | ".join(cell(c) for c in head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in body]
    return "\n".join(lines)


def _demote(text: str) -> str:
    """Markdown headings of ``text`` put under the page's ``h2`` (``#``/``##`` → ``###``)."""
    out = []
    for line in text.splitlines():
        stripped = line.lstrip("#")
        level = len(line) - len(stripped)
        if 0 < level <= 2 and stripped.startswith(" "):
            line = "###" + stripped
        out.append(line)
    return "\n".join(out)


def _check(blocks: list[Block]) -> list[Block]:
    """``blocks`` checked, each ``md`` block without a first heading that repeats the
    section's own (an experiment's Markdown starts with its title)."""
    out: list[Block] = []
    section = ""
    for kind, c in blocks:
        if kind not in KINDS:
            raise ValueError(f"page block kind {kind!r}; allowed: {', '.join(KINDS)}")
        if kind == "h2":
            section = c
        elif kind == "md":
            first, _, rest = c.lstrip("\n").partition("\n")
            if first.lstrip("#").strip() == section and first.startswith("#"):
                c = rest
        out.append((kind, c))
    return out


def to_markdown(blocks: list[Block], out: Path) -> str:
    """The page as Markdown; its figures are copied into ``out`` (named after their folder
    where one of the same name is already there) and linked by name."""
    lines: list[str] = []
    for kind, c in _check(blocks):
        if kind in ("h1", "h2"):
            lines += [("# " if kind == "h1" else "## ") + c, ""]
        elif kind == "p":
            lines += [c, ""]
        elif kind == "banner":
            lines += [f"> **{c}**", ""]
        elif kind == "md":
            lines += [_demote(c).rstrip("\n"), ""]
        elif kind == "table":
            lines += [md_table(c), ""]
        elif kind == "img":
            target = out / c.name
            if c.resolve() != target.resolve():
                target = out / f"{c.parent.name}_{c.name}"
                copy_file(c, target)
            lines += [f"![{c.stem}]({target.name})", ""]
        elif kind == "video":
            path, caption = c
            if path.resolve().parent != out.resolve():
                copy_file(path, out / path.name)
            lines += [f"[{caption}]({path.name})", ""]
        elif kind == "code":
            summary, text = c
            lines += [f"{summary}:", "", "```", text.rstrip("\n"), "```", ""]
    return "\n".join(lines)


def _inline(text: str) -> str:
    return _md().renderInline(text)


def to_html(blocks: list[Block], title: str) -> str:
    """The page as one self-contained HTML document (figures and videos embedded)."""
    body = []
    for kind, c in _check(blocks):
        if kind in ("h1", "h2"):
            body.append(f"<{kind}>{html.escape(c)}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{_inline(c)}</p>")
        elif kind == "banner":
            body.append(f'<div class="banner">{_inline(c)}</div>')
        elif kind == "md":
            body.append(_md().render(_demote(c)))
        elif kind == "table":
            body.append(_md().render(md_table(c)))
        elif kind == "img":
            data = base64.b64encode(c.read_bytes()).decode()
            body.append(f'<figure><img alt="{html.escape(c.stem)}" '
                        f'src="data:image/png;base64,{data}"></figure>')
        elif kind == "video":
            path, caption = c
            data = base64.b64encode(path.read_bytes()).decode()
            body.append(f'<figure><video controls loop muted src="data:video/mp4;base64,'
                        f'{data}"></video><figcaption>{html.escape(caption)}</figcaption>'
                        "</figure>")
        elif kind == "code":
            summary, text = c
            body.append(f"<details><summary>{html.escape(summary)}</summary>"
                        f"<pre>{html.escape(text)}</pre></details>")
    return (f'<!doctype html><html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")


def write_page(blocks: list[Block], out: Path, name: str, title: str) -> tuple[Path, Path]:
    """Write ``out/name.md`` and ``out/name.html``; return their paths."""
    from zmpgait.io.jsonio import atomic_write

    out.mkdir(parents=True, exist_ok=True)
    md, page = out / f"{name}.md", out / f"{name}.html"
    atomic_write(md, to_markdown(blocks, out))
    atomic_write(page, to_html(blocks, title))
    return md, page


__all__ = ["KINDS", "Block", "cell", "md_table", "to_html", "to_markdown", "write_page"]
