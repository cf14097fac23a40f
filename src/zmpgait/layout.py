"""The package's stages and its import graph, read from the code.

The package is laid out as its pipeline, one folder a stage, from the robot up
to the command line (docs/architecture.md). A module may import its own stage
and the stages below it, never one above, and no chain of imports may come
back to where it started. :func:`violations` checks both on the source (every
``import``, at module level or inside a function); :func:`mermaid` draws the
stages and the imports between them for docs/architecture.md. The tests
(tests/apps/test_layout.py) hold the code to both and the document to the picture.

Run ``python -m zmpgait.layout`` to print the picture, ``--write
docs/architecture.md`` to update the page, or ``--check`` to list what breaks
the rules.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from zmpgait.io.safefs import write_text

STAGES: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("base", ("zmpgait", "zmpgait.errors", "zmpgait.io"),
     "errors every module may raise; TOML, JSON, provenance, progress bars"),
    ("robot", ("zmpgait.robot",), "the ERS-7: description, MJCF, kinematics, CoM"),
    ("sim", ("zmpgait.sim",),
     "world, terrain, model, trial runner (C or Warp), trace, randomisation, calibration"),
    ("zmp", ("zmpgait.zmp",), "ZMP maths: support polygon, ZMP curve, LIPM, tracking"),
    ("gait", ("zmpgait.gait",), "gait parameters, presets, loci, planners, heading control"),
    ("measure", ("zmpgait.measure",), "fitness terms, falls, measured ZMP, clearance"),
    ("evolution", ("zmpgait.evolution",),
     "genome, GA and other optimisers, evaluators, check, run folders"),
    ("experiments", ("zmpgait.experiments",), "the paper's experiments, a walk, calibration"),
    ("bench", ("zmpgait.bench",), "throughput, main-job and Ray benchmarks"),
    ("outputs", ("zmpgait.outputs",), "report, paper, videos, viewer, model export"),
    ("apps", ("zmpgait.cli", "zmpgait.api", "zmpgait.envs", "zmpgait.__main__",
              "zmpgait.layout"), "command line, Python API, Gymnasium environment"),
)
"""The stages, lowest first: name, the modules (by dotted prefix) it holds, what it owns."""


ROOT = "zmpgait"
"""The package itself (its ``__init__``): in the base stage, holding no other module."""


@dataclass(frozen=True)
class Graph:
    """The package's modules (dotted name -> file) and their imports (edges)."""

    modules: dict[str, Path]
    edges: dict[str, set[str]]


def package_root() -> Path:
    return Path(__file__).resolve().parent


def read_graph(root: Path | None = None) -> Graph:
    """Every module under ``root`` (the package folder) and what it imports of the package."""
    root = root or package_root()
    base = root.parent
    modules: dict[str, Path] = {}
    for p in sorted(root.rglob("*.py")):
        parts = p.relative_to(base).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = p
    edges: dict[str, set[str]] = defaultdict(set)
    for name, p in modules.items():
        package = name if p.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    mod = ".".join(up + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [mod, *(f"{mod}.{a.name}" for a in node.names)]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for t in targets:
                if t in modules and t != name:
                    edges[name].add(t)
    return Graph(modules, dict(edges))


def stage_of(module: str) -> int:
    """The index in :data:`STAGES` of the stage holding ``module`` (longest prefix)."""
    best, length = -1, -1
    for i, (_, prefixes, _) in enumerate(STAGES):
        for p in prefixes:
            inside = module == p or (p != ROOT and module.startswith(p + "."))
            if inside and len(p) > length:
                best, length = i, len(p)
    if best < 0:
        raise ValueError(f"module {module} is in no stage of zmpgait.layout.STAGES")
    return best


def cycles(graph: Graph) -> list[list[str]]:
    """The import circles: strongly connected components of more than one module
    (Tarjan's algorithm), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph.modules):
        if v not in index:
            visit(v)
    return sorted(out)


def upward(graph: Graph) -> list[tuple[str, str]]:
    """Imports of a module from a stage above its own: ``(importer, imported)``."""
    return sorted((a, b) for a, bs in graph.edges.items() for b in bs
                  if stage_of(b) > stage_of(a))


def violations(graph: Graph | None = None) -> list[str]:
    """What breaks the layout's rules, one line each (empty: none)."""
    graph = graph or read_graph()
    lines = [f"circle: {' -> '.join(c)}" for c in cycles(graph)]
    lines += [f"upward: {a} ({STAGES[stage_of(a)][0]}) imports {b} ({STAGES[stage_of(b)][0]})"
              for a, b in upward(graph)]
    return lines


def stage_edges(graph: Graph | None = None) -> dict[tuple[int, int], int]:
    """Imports between distinct stages: ``(importer stage, imported stage) -> count``."""
    graph = graph or read_graph()
    out: dict[tuple[int, int], int] = defaultdict(int)
    for a, bs in graph.edges.items():
        for b in bs:
            sa, sb = stage_of(a), stage_of(b)
            if sa != sb:
                out[(sa, sb)] += 1
    return dict(out)


def mermaid(graph: Graph | None = None) -> str:
    """The stages and which import which, as a Mermaid flowchart (each arrow:
    importer --> imported). It changes only when a stage starts or stops
    importing another, not with every import, so the page stays current."""
    graph = graph or read_graph()
    lines = ["flowchart BT"]
    for name, _, owns in STAGES:
        lines.append(f'    {name}["{name}<br/>{owns}"]')
    for a, b in sorted(stage_edges(graph)):
        lines.append(f"    {STAGES[a][0]} --> {STAGES[b][0]}")
    return "\n".join(lines)


def write_doc(path: Path) -> None:
    """Replace the ``mermaid`` block of ``path`` (docs/architecture.md) with :func:`mermaid`."""
    text = path.read_text()
    start = text.index("```mermaid\n") + len("```mermaid\n")
    end = text.index("```", start)
    write_text(path, text[:start] + mermaid() + "\n" + text[end:])


def main(argv: list[str]) -> int:
    if "--write" in argv:
        write_doc(Path(argv[argv.index("--write") + 1]))
        return 0
    if "--check" in argv:
        found = violations()
        print("\n".join(found) or "no circles, no upward imports")
        return 1 if found else 0
    print(mermaid())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
