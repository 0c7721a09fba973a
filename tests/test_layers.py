"""The layers of docs/architecture.md, read from the source (every import, at module level or inside a function):
jaxsusp never imports analysis (its command line excepted); jaxsusp's modules form no import cycle; no script,
benchmark or test imports a script or a benchmark (the benchmarks' shared helper ``_timing`` excepted); scripts
and benchmarks use no private name of the library."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT_STEMS = {p.stem for d in ("scripts", "benchmarks") for p in (ROOT / d).glob("*.py")} - {"_timing"}


def _imports(path: Path, package: str | None = None):
    """(module, names) of every import in the file, relative imports resolved against ``package``."""
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, []
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([mod] if mod else []))
            yield mod, [a.name for a in node.names]


def _package_graph(pkg: str) -> dict[str, set[str]]:
    graph = {}
    for p in sorted((ROOT / pkg).glob("*.py")):
        name = f"{pkg}.{p.stem}" if p.stem != "__init__" else pkg
        deps = set()
        for mod, names in _imports(p, pkg):
            if mod == pkg:  # `from . import x` / `from jaxsusp import x`: the submodules x
                deps |= {f"{pkg}.{n}" for n in names if (ROOT / pkg / f"{n}.py").exists()}
            elif mod.startswith(pkg + "."):
                deps.add(mod.split(".")[0] + "." + mod.split(".")[1])
        graph[name] = deps - {name}
    return graph


def test_jaxsusp_never_imports_analysis_but_from_its_command_line():
    offenders = [p.name for p in (ROOT / "jaxsusp").glob("*.py") if p.stem != "cli"
                 and any(m == "analysis" or m.startswith("analysis.") for m, _ in _imports(p, "jaxsusp"))]
    assert offenders == []


def test_no_import_cycle_inside_jaxsusp():
    graph = _package_graph("jaxsusp")
    graph.pop("jaxsusp", None)  # the package face imports lazily by name; its modules are the nodes
    for deps in graph.values():
        deps.discard("jaxsusp")
    state, cycle = {}, []

    def visit(u, stack):
        state[u] = 1
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                cycle.append(stack[stack.index(v):] + [v])
            elif v in graph and not state.get(v):
                visit(v, stack + [v])
        state[u] = 2

    for u in sorted(graph):
        if not state.get(u):
            visit(u, [u])
    assert cycle == [], cycle[:3]
    assert "jaxsusp.host_step" not in graph["jaxsusp.dynamics"]  # the engines meet above both (the seam)


def test_no_script_benchmark_or_test_imports_a_script():
    bad = []
    for d in ("scripts", "benchmarks", "tests"):
        for p in (ROOT / d).glob("*.py"):
            for mod, _ in _imports(p, d):
                if mod.split(".")[0] in SCRIPT_STEMS:
                    bad.append(f"{d}/{p.name} imports {mod}")
            calls = {n.func.attr if isinstance(n.func, ast.Attribute) else getattr(n.func, "id", "")
                     for n in ast.walk(ast.parse(p.read_text())) if isinstance(n, ast.Call)}
            if calls & {"spec_from_file_location", "run_path"} and d != "tests" or "spec_from_file_location" in calls:
                bad.append(f"{d}/{p.name} loads a file as a module")
    assert bad == []


def test_scripts_and_benchmarks_use_no_private_name_of_the_library():
    bad = []
    for d in ("scripts", "benchmarks"):
        for p in (ROOT / d).glob("*.py"):
            tree = ast.parse(p.read_text())
            lib_aliases = set()
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in ("jaxsusp", "analysis"):
                    bad += [f"{d}/{p.name}: {node.module}.{a.name}" for a in node.names
                            if a.name.startswith("_") and not a.name.startswith("__")]
                    lib_aliases |= {a.asname or a.name for a in node.names}
                elif isinstance(node, ast.Import):
                    lib_aliases |= {(a.asname or a.name).split(".")[0] for a in node.names
                                    if a.name.split(".")[0] in ("jaxsusp", "analysis")}
            for node in ast.walk(tree):
                if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                        and node.value.id in lib_aliases and node.attr.startswith("_")
                        and not node.attr.startswith("__")):
                    bad.append(f"{d}/{p.name}: {node.value.id}.{node.attr}")
    assert bad == []
