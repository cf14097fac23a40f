"""Griffe extension for the API reference: Sphinx roles to mkdocstrings cross-references.

The package's docstrings are Google style with Sphinx's cross-reference roles
(``:mod:``, ``:func:``, ``:class:``, ``:data:``, ``:meth:``, ``:attr:``, ``:exc:``,
``:obj:``, ``:const:``, with ``~`` for the short title) and reST's ``::`` before a
literal block. mkdocstrings reads Markdown, where those would show raw, so once
griffe has loaded the package this rewrites every docstring:

- a role whose target is a public object of the package becomes a link,
  ``[`title`][path]``, to the object where it is defined (an imported name is
  followed to its definition). The target is resolved as Python resolves names
  from the docstring's object: its members, then its parents' scope; a dotted
  target is resolved from its first part, and one with leading dots
  (``:mod:`.process```) as a relative import from the docstring's module;
- a role whose target is private (a part of its path starts with ``_``), in a
  ``__main__`` module, or outside the package, becomes inline code, since the API
  reference has no page for it;
- a role whose target is meant to be in the package but is not found (a path
  of the package, a relative one, or a bare name that is neither in scope nor a
  built-in) is logged as a warning naming the docstring and the target
  (``mkdocs build --strict`` then fails) and becomes inline code;
- inside a literal block (after ``::``, fenced, or indented as Markdown's code
  blocks are) a role becomes its title, plain, as code cannot hold links;
- ``text::`` ending a paragraph becomes ``text:``, and a paragraph of only ``::``
  goes, as Sphinx renders them;
- an entry of an ``Args:`` (or ``Attributes:``, ...) section that documents
  several names at once, ``low, high: gene bounds`` as Napoleon reads Google
  style, becomes one entry per name with the same text, the form griffe reads.

As in Sphinx, the title is the target as written (its last part with ``~``),
with ``()`` after a function or method. mkdocs.yml loads it with
``extensions: [docs/sphinx_roles.py:SphinxRoles]``; tests/apps/test_docs.py tests it.
"""

from __future__ import annotations

import builtins
import re
from typing import Any

import griffe

logger = griffe.logger
"""Griffe's logger, which mkdocstrings reports through MkDocs (``--strict`` fails on a warning)."""

ROLE = re.compile(
    r":(?:py:)?(?P<role>mod|func|class|data|meth|attr|exc|obj|const):"
    r"`(?P<short>~)?(?P<target>\.*[A-Za-z_][\w.]*?)(?:\(\))?`"
)
"""A Sphinx role with a Python target, such as ``:func:`~zmpgait.sim.trial.run```."""

CALLABLE_ROLES = frozenset({"func", "meth"})
"""The roles whose title Sphinx writes with ``()`` after it."""


def is_public_path(path: str, package: str) -> bool:
    """Whether the API reference renders the object at dotted ``path``: inside
    ``package``, no part private (``_x``; dunders such as ``__call__`` are public),
    and not in a ``__main__`` module."""
    parts = path.split(".")
    if parts[0] != package:
        return False
    for part in parts[1:]:
        if part == "__main__":
            return False
        if part.startswith("_") and not (part.startswith("__") and part.endswith("__")):
            return False
    return True


def _lookup(collection: Any, path: str) -> griffe.Object | griffe.Alias | None:
    try:
        return collection[path]
    except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None


def resolve(obj: griffe.Object | griffe.Alias, target: str) -> tuple[str, bool]:
    """Where ``target``, written in ``obj``'s docstring, points: ``(path, found)``.

    ``path`` is the dotted path of the object's definition when ``found``, and
    the best guess at it otherwise. A target outside the package (a built-in,
    or a dotted name whose first part is not in scope) counts as found, with
    the path as written."""
    package = obj.package
    inside = package.name + "."
    module = obj if obj.is_module else obj.module
    head, _, rest = target.partition(".")
    candidates: list[str] = []
    scoped: str | None = None  # where the target's first part was resolved to
    if target.startswith("."):
        name = target.lstrip(".")
        base = module.path.split(".")
        if not module.is_init_module:
            base = base[:-1]  # a module's current package is its parent
        up = len(target) - len(name) - 1
        scoped = ".".join([*base[: len(base) - up], name])
        candidates.append(scoped)
    elif head == package.name:
        scoped = target
        candidates.append(target)
    else:
        try:
            scoped = ".".join(filter(None, (obj.resolve(head), rest)))
            candidates.append(scoped)
        except griffe.NameResolutionError:
            pass
        candidates.append(f"{module.path}.{target}")
    for path in candidates:
        found = _lookup(obj.modules_collection, path)
        if found is None:
            continue
        if found.is_alias:
            try:
                return found.final_target.path, True
            except (griffe.AliasResolutionError, griffe.CyclicAliasError):
                return found.target_path, not found.target_path.startswith(inside)
        return found.path, True
    if scoped is not None:
        # in scope but not in the package: numpy.ndarray from ``import numpy as np``
        return scoped, not scoped.startswith(inside)
    if rest:
        return target, True  # a dotted name from outside, such as pathlib.Path
    return target, hasattr(builtins, target)  # OSError


def title(match: re.Match[str]) -> str:
    """What Sphinx shows for a role: the target as written, its last part with
    ``~``, ``()`` after a function or method."""
    target = match["target"]
    shown = target.rpartition(".")[2] if match["short"] else target.lstrip(".")
    return shown + "()" if match["role"] in CALLABLE_ROLES else shown


def convert_roles(text: str, obj: griffe.Object | griffe.Alias) -> tuple[str, list[str]]:
    """``text`` (a docstring of ``obj``) with its Sphinx roles rewritten, and the
    targets that could not be found."""
    missing: list[str] = []
    package = obj.package.name

    def replace(match: re.Match[str]) -> str:
        target, shown = match["target"], title(match)
        path, found = resolve(obj, target)
        if not found:
            missing.append(target)
            return f"`{shown}`"
        if not is_public_path(path, package):
            return f"`{shown}`"
        return f"[`{shown}`][{path}]"

    return ROLE.sub(replace, text), missing


LITERAL = re.compile(r"^(?P<text>.*?)(?P<space>[ \t]?)::[ \t]*$", re.MULTILINE)
"""A line ending in reST's ``::``, the marker of a literal block after it."""


def convert_literal_markers(text: str) -> str:
    """reST's ``text::`` as Sphinx shows it: ``text:``; ``text ::`` as ``text``, and
    a line of only ``::`` removed."""

    def replace(match: re.Match[str]) -> str:
        if not match["text"].strip():
            return match["text"]
        return match["text"] if match["space"] else match["text"] + ":"

    return LITERAL.sub(replace, text)


SECTION = re.compile(
    r"^(?P<indent>[ \t]*)(?:Args|Arguments|Params|Parameters|Keyword Args|Keyword Arguments"
    r"|Other Args|Other Arguments|Other Params|Other Parameters|Attributes):[ \t]*$"
)
"""The header of a Google-style section whose entries are ``name: description``."""

GROUPED = re.compile(
    r"^(?P<indent>[ \t]+)(?P<names>\*{0,2}\w+(?:[ \t]*,[ \t]*\*{0,2}\w+)+)"
    r"(?P<rest>[ \t]*(?:\([^()]*\))?:(?:[ \t].*)?)$"
)
"""An entry naming several parameters: ``low, high: gene bounds``."""


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def split_grouped_entries(text: str) -> str:
    """``text`` with every entry of a parameter or attribute section that names
    several parameters (``a, b: text``) written once per name (``a: text``, then
    ``b: text``), its continuation lines repeated with it."""
    lines = text.split("\n")
    out: list[str] = []
    section: int | None = None  # the indent of the section's header, inside one
    i = 0
    while i < len(lines):
        line = lines[i]
        header = SECTION.match(line)
        if header:
            section = _indent(line)
            out.append(line)
            i += 1
            continue
        if section is not None and line.strip() and _indent(line) <= section:
            section = None
        entry = GROUPED.match(line) if section is not None else None
        if entry is None:
            out.append(line)
            i += 1
            continue
        body = [entry["rest"]]
        j = i + 1
        while j < len(lines) and (not lines[j].strip() or _indent(lines[j]) > _indent(line)):
            j += 1
        while j > i + 1 and not lines[j - 1].strip():
            j -= 1  # trailing blank lines belong to no entry
        body.extend(lines[i + 1:j])
        for name in (n.strip() for n in entry["names"].split(",")):
            out.append(entry["indent"] + name + body[0])
            out.extend(body[1:])
        i = j
    return "\n".join(out)


def _block(lines: list[str], start: int, indent: int, code: set[int]) -> int:
    """Adds to ``code`` the lines from ``start`` indented more than ``indent``
    (blank lines between them too); returns the index of the line after them."""
    end = start
    while end < len(lines) and (not lines[end].strip() or _indent(lines[end]) > indent):
        end += 1
    while end > start and not lines[end - 1].strip():
        end -= 1
    code.update(k for k in range(start, end) if lines[k].strip())
    return end


HEADER = re.compile(r"^[ \t]*[A-Z][\w -]*:[ \t]*$")
"""A Google-style section's header (``Args:``, ``Returns:``, ``Note:``, ...)."""


def code_lines(lines: list[str]) -> set[int]:
    """The indices of the lines of literal blocks: the indented lines after a
    line ending in ``::``, fenced blocks with their fences, and, outside the
    sections, Markdown's code blocks (indented 4 after a blank line)."""
    code: set[int] = set()
    fence: str | None = None
    section: int | None = None  # the indent of the current section's header
    i = 0
    while i < len(lines):
        line, stripped = lines[i], lines[i].strip()
        if stripped and section is not None and _indent(line) <= section:
            section = None
        if fence is not None:
            code.add(i)
            if stripped.startswith(fence):
                fence = None
        elif stripped.startswith(("```", "~~~")):
            fence = stripped[:3]
            code.add(i)
        elif LITERAL.match(line):
            i = _block(lines, i + 1, _indent(line), code)
            continue
        elif section is None and _indent(line) >= 4 and i and not lines[i - 1].strip():
            i = _block(lines, i, 3, code)
            continue
        elif HEADER.match(line):
            section = _indent(line)
        i += 1
    return code


def convert(text: str, obj: griffe.Object | griffe.Alias) -> tuple[str, list[str]]:
    """A docstring of ``obj`` in mkdocstrings' Markdown, and its missing targets.

    Inside a literal block a role becomes its title alone, as plain text."""
    lines = text.split("\n")
    code = code_lines(lines)
    missing: list[str] = []
    for i, line in enumerate(lines):
        if i in code:
            lines[i] = ROLE.sub(title, line)
        else:
            lines[i], found = convert_roles(convert_literal_markers(line), obj)
            missing.extend(found)
    return split_grouped_entries("\n".join(lines)), missing


def _objects(obj: griffe.Object) -> list[griffe.Object]:
    found = [obj]
    for member in obj.members.values():
        if not member.is_alias:
            found.extend(_objects(member))  # type: ignore[arg-type]
    return found


class SphinxRoles(griffe.Extension):
    """Rewrites the docstrings of a package once griffe has loaded all of it."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        for obj in _objects(pkg):
            if obj.docstring is None:
                continue
            text, missing = convert(obj.docstring.value, obj)
            for target in missing:
                logger.warning("%s: docstring cross-reference %r not found", obj.path, target)
            obj.docstring.value = text
