"""The layer order of docs/architecture.md, kept true: a module imports only modules of its own
layer or of the layers below it (imports inside functions and under TYPE_CHECKING included),
and every module of the package is in a layer."""

import ast
import itertools
from fnmatch import fnmatch
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "tscl"

# Lowest first: the pipeline's order, TOML -> specs -> one job's fold -> rows -> store -> reports.
LAYERS = (
    ("foundation", ("tscl", "tscl.foundation", "tscl.foundation.*")),
    ("environments", ("tscl.envs", "tscl.envs.*")),
    ("student", ("tscl.rl", "tscl.rl.*")),
    ("teachers", ("tscl.teachers", "tscl.teachers.*")),
    ("spec", ("tscl.experiments", "tscl.experiments.published_layout", "tscl.experiments.spec")),
    ("parser", ("tscl.experiments.parser",)),
    ("fold", ("tscl.job", "tscl.job.loop")),
    ("rows", ("tscl.job.rows",)),
    ("store", ("tscl.job.migrations", "tscl.job.store")),
    ("job", ("tscl.job.runner",)),
    ("object storage", ("tscl.remote", "tscl.remote.*")),
    ("planning", ("tscl.planning", "tscl.planning.*")),
    ("studies", ("tscl.studies", "tscl.studies.*")),
    ("executors", ("tscl.executors", "tscl.executors.local", "tscl.executors.ray_executor")),
    ("grid", ("tscl.executors.batch",)),
    ("reports", ("tscl.reports", "tscl.reports.*")),
    ("command line", ("tscl.cli", "tscl.cli.*", "tscl.__main__")),
)  # fmt: skip
# The packages, each a run of consecutive layers (docs/architecture.md draws them).
PACKAGES = ("foundation", "envs", "rl", "teachers", "experiments", "job", "remote", "planning", "studies",
            "executors", "reports", "cli")  # fmt: skip


def modules() -> dict[str, Path]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def layer_of(module: str) -> int:
    for index, (_, patterns) in enumerate(LAYERS):
        if any(fnmatch(module, pattern) for pattern in patterns):
            return index
    raise AssertionError(f"{module} is in no layer: add it to LAYERS and docs/architecture.md")


def imports(path: Path, known: set[str]) -> set[str]:
    """The package's modules that the file imports (a `from X import name` of a submodule
    counts as importing the submodule)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            candidates = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
        elif isinstance(node, ast.Import):
            candidates = [a.name for a in node.names]
        else:
            continue
        found.update(c for c in candidates if c in known)
    return found


def test_every_module_is_in_a_layer():
    for module in modules():
        layer_of(module)


def test_the_package_root_holds_packages_and_each_package_is_a_run_of_layers():
    """tscl/ holds its packages (and __init__, __main__) only; each package's modules sit in
    consecutive layers, and the packages come in the layers' order."""
    loose = sorted(
        p.name for p in PACKAGE.glob("*.py") if p.name not in ("__init__.py", "__main__.py")
    )
    assert not loose, f"modules at the package root (give them a package): {loose}"
    assert {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()} == set(PACKAGES)
    spans = {}
    for module in modules():
        if module.count(".") >= 1:
            package = module.split(".")[1]
            spans.setdefault(package, set()).add(layer_of(module))
    for package, layers in spans.items():
        assert layers == set(range(min(layers), max(layers) + 1)), (package, sorted(layers))
    ordered = sorted(PACKAGES, key=lambda p: min(spans[p]))
    assert ordered == list(PACKAGES)
    for first, second in itertools.pairwise(ordered):
        assert max(spans[first]) < min(spans[second]), (first, second)


def test_no_module_imports_against_the_layer_order():
    known = modules()
    upward = []
    for module, path in sorted(known.items()):
        for target in sorted(imports(path, set(known)) - {module}):
            if layer_of(target) > layer_of(module):
                upward.append(
                    f"{module} ({LAYERS[layer_of(module)][0]}) imports {target} "
                    f"({LAYERS[layer_of(target)][0]})"
                )
    assert not upward, "imports against the layer order:\n" + "\n".join(upward)


def test_the_check_sees_an_upward_import(tmp_path):
    """The check itself can fail: a store module importing a report is caught."""
    planted = tmp_path / "store.py"
    planted.write_text("def f():\n    from tscl.reports.build import build_table\n")
    targets = imports(planted, set(modules()))
    assert targets == {"tscl.reports.build"}
    assert layer_of("tscl.reports.build") > layer_of("tscl.job.store")


def test_the_architecture_page_names_every_layer_and_module():
    page = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    for name, _ in LAYERS:
        assert f"**{name}**" in page, f"docs/architecture.md lacks the layer {name!r}"
    for module, path in modules().items():
        if path.name != "__init__.py" and module != "tscl.__main__":
            relative = path.relative_to(PACKAGE.parent).as_posix()
            assert f"`{relative}`" in page, f"docs/architecture.md lacks {relative}"


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_no_import_circle_inside_a_layer():
    """Two modules that import each other, directly or around a longer circle (imports inside
    functions included), are one module in two files: the layer order cannot see them."""
    known = modules()
    graph = {module: imports(path, set(known)) - {module} for module, path in known.items()}
    cycles = import_cycles(graph)
    assert not cycles, "import circles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_the_circle_check_sees_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}}
    assert import_cycles(graph) == [["a", "b", "c"]]


def test_mutation_testing_mutates_modules_that_exist_and_runs_tests_that_exist():
    """pyproject's mutmut paths once named two modules that had been renamed, so the
    statistics module was not mutated though docs/testing.md gave it a score."""
    import tomllib

    config = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["mutmut"]
    root = PACKAGE.parent
    missing = [p for p in (*config["only_mutate"], *config["pytest_add_cli_args_test_selection"])
               if not (root / p).exists()]  # fmt: skip
    assert not missing, f"pyproject.toml [tool.mutmut] names what does not exist: {missing}"
