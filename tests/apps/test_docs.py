"""The documentation site: the API pages name every public module, the Griffe
extension that turns the docstrings' Sphinx roles into cross-references, and
``mkdocs build --strict`` with a look at what it renders."""

from __future__ import annotations

import importlib.util
import logging
import os
import re
import subprocess
import sys
import textwrap
from html.parser import HTMLParser
from pathlib import Path

import griffe
import pytest

from zmpgait import layout

ROOT = Path(__file__).resolve().parents[2]
API = ROOT / "docs" / "api"
DIRECTIVE = re.compile(r"^::: (\S+)\s*$", re.MULTILINE)


def _roles_module():
    path = ROOT / "docs" / "sphinx_roles.py"
    spec = importlib.util.spec_from_file_location("docs_sphinx_roles", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ROLES = _roles_module()


# -- the API pages ---------------------------------------------------------


def _public_modules() -> set[str]:
    """Every module of src/zmpgait with no private part and no ``__main__`` (walking the folder)."""
    src = ROOT / "src"
    names = set()
    for p in (src / "zmpgait").rglob("*.py"):
        parts = list(p.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if any(part.startswith("_") for part in parts):
            continue
        names.add(".".join(parts))
    return names


def _documented() -> dict[str, str]:
    """Module -> the API page (stage name) whose ``::: module`` directive renders it."""
    found: dict[str, str] = {}
    for page in sorted(API.glob("*.md")):
        for name in DIRECTIVE.findall(page.read_text()):
            assert name not in found, f"{name} is rendered twice: {found[name]}.md, {page.stem}.md"
            found[name] = page.stem
    return found


def test_every_public_module_is_on_the_api_page_of_its_stage():
    documented = _documented()
    modules = _public_modules()
    assert "zmpgait.sim.trial" in modules and "zmpgait.cli.__main__" not in modules
    missing = [f"docs/api/{layout.STAGES[layout.stage_of(m)][0]}.md lacks '::: {m}'"
               for m in sorted(modules - set(documented))]
    assert not missing, "\n".join(missing)
    assert sorted(set(documented) - modules) == [], (
        "API pages render modules that are not public modules of src/zmpgait")
    wrong = [f"{m} is on docs/api/{page}.md, its stage is {layout.STAGES[layout.stage_of(m)][0]}"
             for m, page in documented.items() if layout.STAGES[layout.stage_of(m)][0] != page]
    assert not wrong, "\n".join(wrong)


def test_every_stage_has_an_api_page_in_the_nav():
    nav = (ROOT / "mkdocs.yml").read_text()
    for name, _, _ in layout.STAGES:
        assert (API / f"{name}.md").is_file(), name
        assert f"{name}: api/{name}.md" in nav, name


# -- the Sphinx roles extension --------------------------------------------

TOY = {
    "toypkg/__init__.py": '''"""Toy. See :mod:`.sub` and :mod:`toypkg.sub.inner`."""
''',
    "toypkg/sub/__init__.py": '''"""Sub."""
''',
    "toypkg/sub/inner.py": '''"""Inner: :func:`helper`, :func:`~toypkg.sub.inner.helper`,
:class:`Thing`, :attr:`Thing.size`, :meth:`~Thing.grow`, :data:`LIMIT`, :func:`_hidden`,
:class:`numpy.ndarray`, :exc:`OSError`, :mod:`.other`, :func:`Alias`, :py:func:`helper`.

Layout::

    a/b  (:class:`~toypkg.sub.inner.Thing`, :func:`nowhere`)

```
:func:`helper`
```

Args:
    x: a value

        indented in a section: :func:`helper`.

Table:

    a  :func:`helper`
"""

import numpy as np

from toypkg.sub.other import far as Alias

LIMIT = 3
"""A limit: :class:`np.ndarray`."""

TABLES = ()
"""Tables.

    [ga]  see :class:`Thing`

Then :class:`Thing`."""


def helper():
    """Help."""


def _hidden():
    """Hidden."""


class Thing:
    """A thing.

    Attributes:
        size, mass: its size and mass
            in SI units.
        colour: its colour.
    """

    size: float = 1.0

    def grow(self, low: int, high: int, *args, **kwargs) -> None:
        """Grow. Note: low, high: not an entry outside a section.

        Args:
            low, high: the bounds
                [m].
            *args, **kwargs: as for :func:`helper`.

        Returns:
            nothing.
        """
''',
    "toypkg/sub/other.py": '''"""Other: :func:`missing_name`, :func:`toypkg.nowhere`,
:class:`pathlib.Path`, :mod:`.gone`."""


def far():
    """Far."""
''',
}


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    """The toy package loaded by griffe with the extension, and the warnings it logged."""
    root = tmp_path_factory.mktemp("toy")
    for rel, text in TOY.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    records: list[logging.LogRecord] = []
    handler = logging.Handler()
    handler.emit = records.append
    log = logging.getLogger("griffe")
    log.addHandler(handler)
    try:
        pkg = griffe.load("toypkg", search_paths=[root], resolve_aliases=False,
                          extensions=griffe.load_extensions(ROLES.SphinxRoles))
    finally:
        log.removeHandler(handler)
    return pkg, [r.getMessage() for r in records if r.levelno >= logging.WARNING]


def test_roles_become_links_to_where_the_objects_are_defined(toy):
    pkg, _ = toy
    assert pkg.docstring.value == (
        "Toy. See [`sub`][toypkg.sub] and [`toypkg.sub.inner`][toypkg.sub.inner].")
    assert pkg["sub.inner"].docstring.value == textwrap.dedent("""\
        Inner: [`helper()`][toypkg.sub.inner.helper], [`helper()`][toypkg.sub.inner.helper],
        [`Thing`][toypkg.sub.inner.Thing], [`Thing.size`][toypkg.sub.inner.Thing.size], \
[`grow()`][toypkg.sub.inner.Thing.grow], [`LIMIT`][toypkg.sub.inner.LIMIT], `_hidden()`,
        `numpy.ndarray`, `OSError`, [`other`][toypkg.sub.other], \
[`Alias()`][toypkg.sub.other.far], [`helper()`][toypkg.sub.inner.helper].

        Layout:

            a/b  (Thing, nowhere())

        ```
        helper()
        ```

        Args:
            x: a value

                indented in a section: [`helper()`][toypkg.sub.inner.helper].

        Table:

            a  [`helper()`][toypkg.sub.inner.helper]""")
    # numpy as imported in the module: outside the package, inline code, no warning
    assert pkg["sub.inner.LIMIT"].docstring.value == "A limit: `np.ndarray`."
    # a Markdown code block: the title alone
    assert pkg["sub.inner.TABLES"].docstring.value == (
        "Tables.\n\n    [ga]  see Thing\n\nThen [`Thing`][toypkg.sub.inner.Thing].")


def test_targets_meant_for_the_package_but_missing_are_warned_about(toy):
    pkg, warnings = toy
    assert pkg["sub.other"].docstring.value == (
        "Other: `missing_name()`, `toypkg.nowhere()`,\n`pathlib.Path`, `gone`.")
    assert sorted(warnings) == sorted(
        f"toypkg.sub.other: docstring cross-reference {t!r} not found"
        for t in ("missing_name", "toypkg.nowhere", ".gone"))


def test_grouped_entries_become_one_entry_a_name_that_griffe_reads(toy):
    pkg, _ = toy
    grow = pkg["sub.inner.Thing.grow"]
    assert grow.docstring.value == textwrap.dedent("""\
        Grow. Note: low, high: not an entry outside a section.

        Args:
            low: the bounds
                [m].
            high: the bounds
                [m].
            *args: as for [`helper()`][toypkg.sub.inner.helper].
            **kwargs: as for [`helper()`][toypkg.sub.inner.helper].

        Returns:
            nothing.""")
    sections = grow.docstring.parse("google", warnings=False)
    params = next(s for s in sections if s.kind.value == "parameters").value
    assert [(p.name, p.description) for p in params] == [
        ("low", "the bounds\n[m]."), ("high", "the bounds\n[m]."),
        ("*args", "as for [`helper()`][toypkg.sub.inner.helper]."),
        ("**kwargs", "as for [`helper()`][toypkg.sub.inner.helper].")]
    attributes = pkg["sub.inner.Thing"].docstring.parse("google", warnings=False)[1].value
    assert [a.name for a in attributes] == ["size", "mass", "colour"]


@pytest.mark.parametrize(("text", "expected"), [
    ("Layout::\n\n    a", "Layout:\n\n    a"),
    ("the line ::\n\n    a", "the line\n\n    a"),
    ("Text.\n\n::\n\n    a", "Text.\n\n\n\n    a"),
    ("ratio a::b stays", "ratio a::b stays"),
    ("  indented:: \n", "  indented:\n"),
])
def test_literal_block_markers_read_as_sphinx_shows_them(text, expected):
    assert ROLES.convert_literal_markers(text) == expected


def test_public_paths():
    assert ROLES.is_public_path("zmpgait.sim.trial.Simulator.__call__", "zmpgait")
    assert not ROLES.is_public_path("zmpgait.sim.trial._Batch", "zmpgait")
    assert not ROLES.is_public_path("zmpgait.cli.__main__.main", "zmpgait")
    assert not ROLES.is_public_path("numpy.ndarray", "zmpgait")


# -- the built site ----------------------------------------------------------


class _Page(HTMLParser):
    """A built page's ids, internal links, signatures and text (scripts left out)."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.ids: set[str] = set()
        self.links: list[str] = []
        self.signatures: list[str] = []
        self.chunks: list[str] = []
        self._signature: list[str] | None = None
        self._depth = 0
        self._skip = 0
        self.feed(text)
        self.text = " ".join("".join(self.chunks).split())

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "a" and "autorefs-internal" in (a.get("class") or ""):
            self.links.append(a["href"])
        if tag in ("script", "style"):
            self._skip += 1
        if tag == "div":
            if self._signature is not None:
                self._depth += 1
            elif "doc-signature" in (a.get("class") or ""):
                self._signature, self._depth = [], 1

    def handle_endtag(self, tag):
        if tag in ("script", "style"):
            self._skip -= 1
        if tag == "div" and self._signature is not None:
            self._depth -= 1
            if self._depth == 0:
                self.signatures.append(" ".join("".join(self._signature).split()))
                self._signature = None

    def handle_data(self, data):
        if self._skip:
            return
        self.chunks.append(data)
        if self._signature is not None:
            self._signature.append(data)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet",
         "--config-file", str(ROOT / "mkdocs.yml"), "--site-dir", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=240,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert run.returncode == 0, run.stdout + run.stderr
    return out


@pytest.mark.e2e
def test_the_site_builds_strict_with_every_page(site):
    assert (site / "index.html").is_file()
    for name, _, _ in layout.STAGES:
        assert (site / "api" / name / "index.html").is_file(), name
    assert not list(site.rglob("*.py")), "the extension's source is published as a page"


@pytest.mark.e2e
def test_an_api_page_shows_signatures_docstrings_and_working_links(site):
    page = _Page((site / "api" / "robot" / "index.html").read_text())
    assert "leg_ik(geom: LegGeometry, target: ArrayLike, point: str = 'paw') -> IKResult" in (
        page.signatures)
    assert "Closed-form IK of one leg, left-leg form." in page.text
    assert "zmpgait.robot.kinematics" in page.ids and "zmpgait.robot.kinematics.leg_ik" in page.ids
    # the Sphinx roles became links, and every link lands on an anchor that exists
    assert "#zmpgait.robot.kinematics.IKResult" in page.links
    pages: dict[Path, _Page] = {}

    def parsed(path: Path) -> _Page:
        if path not in pages:
            pages[path] = _Page(path.read_text())
        return pages[path]

    for stage, _, _ in layout.STAGES:
        path = (site / "api" / stage / "index.html").resolve()
        here = parsed(path)
        assert not re.search(r":(mod|func|class|data|meth|attr|exc|obj):`", here.text), stage
        assert "][zmpgait." not in here.text, f"{stage}: a cross-reference left as text"
        for href in here.links:
            rel, _, anchor = href.partition("#")
            target = (path.parent / rel / "index.html").resolve() if rel else path
            assert anchor in parsed(target).ids, f"{stage}: {href}"


@pytest.mark.e2e
def test_the_maths_is_marked_for_mathjax(site):
    html = (site / "method" / "index.html").read_text()
    assert html.count('class="arithmatex"') > 50
    assert "$$" not in _Page(html).text
