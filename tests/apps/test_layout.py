"""The package is laid out as its pipeline: no import circle, no import from a
stage above, every module in a stage, and docs/architecture.md's picture is
the one the code draws."""

from pathlib import Path

from zmpgait import layout

DOC = Path(__file__).resolve().parents[2] / "docs" / "architecture.md"


def test_no_circles_and_no_upward_imports():
    assert layout.violations() == []


def test_every_module_is_in_a_stage_and_every_stage_holds_one():
    graph = layout.read_graph()
    stages = {layout.stage_of(m) for m in graph.modules}
    assert stages == set(range(len(layout.STAGES)))


def test_the_checker_finds_a_circle_and_an_upward_import():
    g = layout.Graph(
        modules={"zmpgait.robot.a": Path("a"), "zmpgait.robot.b": Path("b"),
                 "zmpgait.sim.c": Path("c")},
        edges={"zmpgait.robot.a": {"zmpgait.robot.b", "zmpgait.sim.c"},
               "zmpgait.robot.b": {"zmpgait.robot.a"}})
    assert layout.cycles(g) == [["zmpgait.robot.a", "zmpgait.robot.b"]]
    assert layout.upward(g) == [("zmpgait.robot.a", "zmpgait.sim.c")]
    assert len(layout.violations(g)) == 2


def test_the_architecture_page_shows_the_stages_as_the_code_has_them():
    text = DOC.read_text()
    block = text.split("```mermaid\n", 1)[1].split("```", 1)[0].strip()
    assert block == layout.mermaid().strip(), (
        "docs/architecture.md is stale: python -m zmpgait.layout --write docs/architecture.md")


def test_no_module_is_over_500_lines():
    long = {str(p.relative_to(layout.package_root().parent)): n
            for p in layout.package_root().rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 500}
    assert long == {}


def test_the_tests_mirror_the_stages():
    """Every test file sits in the folder of a stage (tests/<stage>/)."""
    tests = Path(__file__).resolve().parents[1]
    stages = {name for name, _, _ in layout.STAGES}
    folders = {p.parent.name for p in tests.rglob("test_*.py")}
    assert folders <= stages and not list(tests.glob("test_*.py"))
