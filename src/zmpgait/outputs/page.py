"""A page of blocks, written as Markdown beside its figures and as one self-contained HTML file.

Every report of the project (the experiments', a run's) is a list of
:data:`Block` s: headings, paragraphs, Markdown text (the tables the
experiments write), tables, figures, videos, configuration listings and
banners. :func:`to_markdown` writes them as a Markdown file whose figures are
copied beside it; :func:`to_html` as one HTML page with every figure and video
embedded, so that the page can be mailed or archived on its own. Markdown is
rendered by markdown-it-py (CommonMark with GitHub's tables), so a heading,
an escaped ``\\|`` or emphasis inside a table cell renders as it does on
GitHub.

A page contains only what its run wrote, as text: the strings a folder's files
hold go into a paragraph through :func:`text` (every Markdown and HTML
character escaped) or :func:`code` (a code span no backtick can leave);
headings, table cells and listings are text by kind (escaped here); an
experiment's Markdown (an ``md`` block) renders its tables and emphasis but
no link, image or HTML (:func:`inert`); the HTML renderer has links, images
and raw HTML switched off besides. Figures and videos are read as their
folder's own files (no link followed, no FIFO waited on, at most
:data:`~zmpgait.io.readers.MEDIA_MAX` bytes) and embedded as ``data:`` URLs:
the page loads nothing from anywhere.
"""

from __future__ import annotations

import base64
import html
import re
from functools import cache
from pathlib import Path
from typing import Any
from urllib.parse import quote

from markdown_it import MarkdownIt

from zmpgait.io.readers import MEDIA_MAX, own_file, read_bytes
from zmpgait.io.safefs import write_bytes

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
    # no links, images or raw HTML whatever the text: a page loads nothing
    return (MarkdownIt("commonmark", {"html": False}).enable("table")
            .disable(["link", "image", "autolink", "html_inline", "html_block"]))


_SPECIAL = frozenset("\\`*_[]<>&|~#!")
"""Characters that start Markdown (or HTML) inside a line: escaped in :func:`text`."""
_LINE_START = re.compile(r"^([-+=]|\d+[.)])")


def _one_line(value: object) -> str:
    return re.sub(r"[\r\n\t\f\v]", " ", str(value))


def text(value: object) -> str:
    """``value`` as Markdown inline text that renders as itself: every character
    that could start Markdown or HTML backslash-escaped (CommonMark renders
    ``\\[`` as ``[``), a list or heading marker at its start too, on one line."""
    out = "".join("\\" + ch if ch in _SPECIAL else ch for ch in _one_line(value))
    m = _LINE_START.match(out)
    return out if m is None else f"{out[:m.end() - 1]}\\{out[m.end() - 1:]}"


def code(value: object) -> str:
    """``value`` as a Markdown code span that renders as itself: fenced by more
    backticks than any run inside it (a backtick in a folder name cannot end it)."""
    s = _one_line(value)
    if not s:
        return ""
    fence = "`" * (max((len(r) for r in re.findall(r"`+", s)), default=0) + 1)
    pad = " " if s[0] in "` " or s[-1] in "` " else ""
    return f"{fence}{pad}{s}{pad}{fence}"


def cell(value: object) -> str:
    """``value`` as the text of one cell of a Markdown table (:func:`text`, so ``|``
    is escaped too, on one line)."""
    return text(value)


def _inert_line(line: str) -> str:
    """One line of Markdown without a link, an image or HTML: ``[``, ``]`` and ``<``
    outside code spans escaped (escapes already there kept), a backtick that opens
    no code span escaped."""
    out, i, n = [], 0, len(line)
    while i < n:
        ch = line[i]
        if ch == "\\" and i + 1 < n:  # an escape already: kept as it is
            out.append(line[i:i + 2])
            i += 2
        elif ch == "`":
            j = i
            while j < n and line[j] == "`":
                j += 1
            run = j - i
            for m in re.finditer(r"`+", line[j:]):
                if len(m.group()) == run:  # the code span's end: all of it kept
                    end = j + m.end()
                    out.append(line[i:end])
                    i = end
                    break
            else:
                out.append("\\`" * run)
                i = j
        else:
            out.append("\\" + ch if ch in "[]<" else ch)
            i += 1
    return "".join(out)


def inert(markdown: str) -> str:
    """Markdown text (an experiment's tables) that renders its tables, emphasis and
    code but no link, image or HTML: :func:`_inert_line` on every line outside a
    fenced code block."""
    out, fence = [], ""
    for line in markdown.split("\n"):
        stripped = line.strip()
        m = re.match(r" {0,3}(`{3,}|~{3,})", line)
        if fence:
            if stripped and set(stripped) == {fence[0]} and len(stripped) >= len(fence):
                fence = ""
            out.append(line)
        elif m:
            fence = m.group(1)
            out.append(line)
        else:
            out.append(_inert_line(line))
    return "\n".join(out)


def _fence(listing: str) -> str:
    """A code fence longer than any run of backticks in ``listing`` (at least 3)."""
    return "`" * max(3, max((len(r) for r in re.findall(r"`+", listing)), default=0) + 1)


def _media(path: Path, what: str) -> bytes:
    """A figure's or a video's bytes, read as its folder's own file."""
    return read_bytes(path, what, MEDIA_MAX, follow=False)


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
    here = out.resolve()
    for kind, c in _check(blocks):
        if kind in ("h1", "h2"):
            lines += [("# " if kind == "h1" else "## ") + text(c), ""]
        elif kind == "p":
            lines += [c, ""]
        elif kind == "banner":
            lines += [f"> **{c}**", ""]
        elif kind == "md":
            lines += [inert(_demote(c)).rstrip("\n"), ""]
        elif kind == "table":
            lines += [md_table(c), ""]
        elif kind == "img":
            target = out / c.name
            if c.parent.resolve() != here:
                target = out / f"{c.parent.name}_{c.name}"
                write_bytes(target, _media(c, "figure"))
            else:
                own_file(c, "figure")
            lines += [f"![{text(c.stem)}]({quote(target.name)})", ""]
        elif kind == "video":
            path, caption = c
            if path.parent.resolve() != here:
                write_bytes(out / path.name, _media(path, "video"))
            else:
                own_file(path, "video")
            lines += [f"[{text(caption)}]({quote(path.name)})", ""]
        elif kind == "code":
            summary, listing = c
            fence = _fence(listing)
            lines += [f"{text(summary)}:", "", fence, listing.rstrip("\n"), fence, ""]
    return "\n".join(lines)


def _inline(markdown: str) -> str:
    return _md().renderInline(markdown)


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
            body.append(_md().render(inert(_demote(c))))
        elif kind == "table":
            body.append(_md().render(md_table(c)))
        elif kind == "img":
            data = base64.b64encode(_media(c, "figure")).decode()
            body.append(f'<figure><img alt="{html.escape(c.stem)}" '
                        f'src="data:image/png;base64,{data}"></figure>')
        elif kind == "video":
            path, caption = c
            data = base64.b64encode(_media(path, "video")).decode()
            body.append(f'<figure><video controls loop muted src="data:video/mp4;base64,'
                        f'{data}"></video><figcaption>{html.escape(caption)}</figcaption>'
                        "</figure>")
        elif kind == "code":
            summary, listing = c
            body.append(f"<details><summary>{html.escape(summary)}</summary>"
                        f"<pre>{html.escape(listing)}</pre></details>")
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


__all__ = ["KINDS", "Block", "cell", "code", "inert", "md_table", "text", "to_html",
           "to_markdown", "write_page"]
