"""The layer rule of ``kkv_analysis``, and the tests that keep it.

The rule
--------
Every module of the package belongs to one layer. A module may import modules
of its own layer or of a lower one, never of a higher one; and no modules
import each other, directly or round a longer loop (no import cycle), inside a
layer either. Imports inside functions count like imports at the top of a
module: a deferred import hides a dependency, it does not remove it.

====  ==========  ==============================================================
L0    base        ``errors``, ``evidence`` (the grades of verdicts), ``limits``, ``parameters``, ``progress``, the package
                  root (``kkv_analysis/__init__.py``: the version) and ``report/``
L1    blocks      ``blocks/``
L2    loop        ``scenario``, ``closed_loop``, ``preflight``, ``integrators``,
                  ``methods`` (the registry of control methods)
L3    run         ``simulation``, ``engine/``, ``metrics``, ``stops`` (stop conditions),
                  ``runs`` (the result of a run)
L4    analysis    ``linear/``, ``audit/``, ``montecarlo/``
L5    studies     ``studies/``
L6    cli         ``cli`` and ``__main__`` (``python -m kkv_analysis``)
====  ==========  ==============================================================

Why these layers
----------------
* **L0 holds what knows nothing of the vehicle.** The error types, the size
  limits, the validated-parameter machinery and the progress reporting are used
  everywhere. ``report/`` is the document and serialisation toolkit (the typst
  writer, SVG figures, the JSON encoder, the typed-result round trip, atomic
  files, output staging, provenance): it imports only L0, and lower layers use
  it (``linear/operating_point.py`` derives its records from
  ``report.typed``). The *reports of the studies* -- what a PDF says -- are not
  in ``report/``: they are the ``studies/<kind>/report.py`` modules, in L5. So
  the structure rule's "studies -> report" reads, in code, as "a study module
  imports its own ``report`` module".
* **L1 blocks** are the four python-control systems of the loop and the
  shared mathematics of the paper (one module per block).
* **L2 loop** wires the blocks by signal name (``closed_loop``), describes a
  run (``scenario``), checks it before it starts (``preflight``) and holds the
  fixed-step integrators.
* **L3 run** simulates the loop on either engine (``simulation``,
  ``engine/``) and measures the trajectories (``metrics``).
* **L4 analysis** builds on runs and loops: trim, linearisation and margins
  (``linear/``), the proof audit (``audit/``), Monte Carlo sampling and its
  statistics (``montecarlo/``). Between them the arrows run one way
  (:data:`ANALYSIS_RANKS`): ``linear`` is the lowest, ``audit`` and
  ``montecarlo`` may import it and never each other; none imports a study.
* **L5 studies** turn a TOML file into a typed result and a PDF. A study kind
  is one package, ``studies/<kind>/``; inside it the dependencies point one way
  (:data:`STUDY_MODULE_RANKS`): ``config`` (the validated settings) <
  ``result`` (typed result, and the constants and helpers the report shares
  with the study) < ``figures``, ``verdicts`` < ``report`` < ``rerun`` (the
  retune study's re-runs of the others, part of its run) < ``study`` (``load``,
  ``run``, ``render``). A module may import a module of a lower rank of its own
  study, and of another study one of its own rank or lower, the two modules
  that run studies counting as one rank there (a report may import another
  study's report, never a study's run). The shared modules
  (``studies/*.py``: the registry, the key reference, the protocol, the
  common helpers) are below every study package except the registry and
  the key reference, which name them.
* **L6 cli** is the command line, on top of everything.

What counts as an import
------------------------
``import a.b`` and ``from a.b import c`` anywhere in a module (top level,
functions, ``if TYPE_CHECKING:`` blocks), relative imports resolved against
the module's package. ``from package import name`` is an edge to the submodule
``package.name`` when one exists, else to ``package`` (its ``__init__``). A
string constant that is exactly the dotted name of a package module (the study
registry's ``"kkv_analysis.studies.margins.study"``, handed to
``importlib.import_module``) is an import too. Python also runs a package's
``__init__`` before any of its submodules; that implicit edge is not counted
(else every package that re-exports its submodules would be a cycle).

Known exceptions
----------------
:data:`KNOWN_CYCLES` lists the cycles allowed today, each with the reason and
who removes it; an entry that no longer matches a cycle fails the test, so the
list cannot go stale. :data:`PRIVATE_CONTROL_USES` lists, per module and
function, the uses of python-control's private API with the reason for each.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = "kkv_analysis"
PACKAGE_DIR = Path(__file__).resolve().parents[1] / PACKAGE
REPO = PACKAGE_DIR.parent

#: Layer of each top-level module or subpackage of ``kkv_analysis`` ("" is the package root).
LAYERS: dict[str, int] = {
    "": 0, "errors": 0, "evidence": 0, "limits": 0, "parameters": 0, "progress": 0, "report": 0,
    "blocks": 1,
    "scenario": 2, "closed_loop": 2, "preflight": 2, "integrators": 2, "methods": 2,
    "simulation": 3, "engine": 3, "metrics": 3, "stops": 3, "runs": 3,
    "linear": 4, "audit": 4, "montecarlo": 4,
    "studies": 5,
    "cli": 6, "__main__": 6,
}
LAYER_NAMES = ("base", "blocks", "loop", "run", "analysis", "studies", "cli")

#: The rule inside a study package ``studies/<kind>/``: each module's rank by its name. A module imports modules
#: of a lower rank of its own study; of another study, modules of its own rank or lower, where the modules that
#: run studies (rank :data:`RUN_RANK` and up: the retune study's ``rerun``, every ``study``) count as one rank.
STUDY_MODULE_RANKS: dict[str, int] = {"config": 0, "result": 1, "figures": 2, "verdicts": 2, "report": 3,
                                      "rerun": 4, "study": 5}
RUN_RANK = 4

#: The rule between the analysis packages (L4): one may import another of a strictly lower rank only.
ANALYSIS_RANKS: dict[str, int] = {"linear": 0, "audit": 1, "montecarlo": 1}

#: Import cycles allowed today: (the modules of the cycle, exactly, and why). Delete an entry when its cycle is gone
#: (the test says so).
KNOWN_CYCLES: list[tuple[frozenset[str], str]] = [
    # none today (the engine/driver.py <-> simulation.py cycle went with issue 14's stops.py and runs.py)
]

#: python-control private attributes that are used on its systems whatever the object's name.
PRIVATE_SYSTEM_METHODS = frozenset({"_rhs", "_out", "_update_params"})

_INTERCONNECT_PARAMS = ("InterconnectedSystem._update_params: pushes the run's parameter values into every "
                        "subsystem of the interconnect (python-control 0.10 has no public setter; the public "
                        "route, passing params= to input_output_response, rebuilds them on every call)")
_INTERCONNECT_RHS = ("InterconnectedSystem._rhs: the closed loop's vector field f(t, x) with the parameters set, "
                     "for our own integrator (python-control's public API only simulates through "
                     "input_output_response)")

#: Allowed uses of python-control's private API: (file relative to the repository, enclosing function or "<module>",
#: attribute) -> the reason. One entry covers every use of that attribute in that function. An entry that matches
#: no use fails the test: delete it when the use goes.
PRIVATE_CONTROL_USES: dict[tuple[str, str, str], str] = {
    # the interconnect engine's run: parameters once, then the vector field at every stage of our own integrator
    ("kkv_analysis/simulation.py", "_simulate", "_update_params"): _INTERCONNECT_PARAMS,
    ("kkv_analysis/simulation.py", "_simulate.loop_rhs", "_rhs"): _INTERCONNECT_RHS,
    # the start-of-run check: the derivative at t = 0 must be finite before any step
    ("kkv_analysis/preflight.py", "first_step_check", "_update_params"): _INTERCONNECT_PARAMS,
    ("kkv_analysis/preflight.py", "first_step_check", "_rhs"): "the loop's derivative at t = 0, checked finite "
                                                               "before a run starts (" + _INTERCONNECT_RHS + ")",
    # the loop's outputs gathered signal by signal, NaN-robust (see ClosedLoop.outputs' docstring)
    ("kkv_analysis/closed_loop.py", "ClosedLoop.outputs", "_out"): (
        "NonlinearIOSystem._out of each subsystem: the interconnect's outputs settled signal by signal, so one "
        "undefined diagnostic does not turn every signal into NaN (the public InterconnectedSystem.output "
        "multiplies by the connection matrix, and 0 * NaN = NaN)"),
    # the trim: the closed loop's residual, and the plant alone
    ("kkv_analysis/linear/trim.py", "closed_loop_residual", "_update_params"): _INTERCONNECT_PARAMS,
    ("kkv_analysis/linear/trim.py", "closed_loop_residual", "_rhs"): (
        "the residual f(x) the trim drives to zero (" + _INTERCONNECT_RHS + ")"),
    ("kkv_analysis/linear/trim.py", "trim_closed_loop.done", "_update_params"): (
        "the trim's outputs (u and every signal at the operating point) read with ClosedLoop.outputs, which needs "
        "the run's parameters on the interconnect: " + _INTERCONNECT_PARAMS),
    ("kkv_analysis/linear/trim.py", "_required_acceleration", "_update_params"): (
        "NonlinearIOSystem._update_params of the plant alone: the scenario's mass properties, before its omega'"),
    ("kkv_analysis/linear/trim.py", "_required_acceleration", "_rhs"): (
        "NonlinearIOSystem._rhs of the plant alone: the angular acceleration the trim torque must cancel"),
    ("kkv_analysis/linear/trim.py", "trim_plant", "_update_params"): (
        "NonlinearIOSystem._update_params of the plant alone: the parameters of the residual check after "
        "find_operating_point"),
    ("kkv_analysis/linear/trim.py", "trim_plant", "_rhs"): (
        "NonlinearIOSystem._rhs of the plant alone: the residual of the plant trim find_operating_point returned"),
    # the linearisation: control.linearize's forward differences, each block evaluated once per distinct argument
    ("kkv_analysis/linear/jacobian.py", "forward_difference", "_update_params"): (
        "the linearisation's parameter values pushed into the system exactly as control.linearize does it "
        "first: " + _INTERCONNECT_PARAMS),
    ("kkv_analysis/linear/jacobian.py", "BlockMemo.evaluate", "_out"): (
        "NonlinearIOSystem._out of one block: the output function control.linearize evaluates through the "
        "interconnect's _compute_static_io, here once per distinct (x, u) of the block"),
    ("kkv_analysis/linear/jacobian.py", "BlockMemo.evaluate", "_rhs"): (
        "NonlinearIOSystem._rhs of one block: the vector field control.linearize differences, here once per "
        "distinct (x, u) of the block"),
    # the benchmark compares the interconnect's own vector field with the compiled one
    ("benchmarks/bench_paper_scenario.py", "main", "_update_params"): (
        "the benchmark times the interconnect's own vector field: " + _INTERCONNECT_PARAMS),
    ("benchmarks/bench_paper_scenario.py", "main", "_rhs"): (
        "the benchmark times the interconnect's own vector field against the compiled one: " + _INTERCONNECT_RHS),
}

#: Where the private-API check looks (the package, and the scripts users and maintainers run).
PRIVATE_API_SCOPE = ("kkv_analysis", "examples", "benchmarks")


# ------------------------------------------------------------------------------------------------ the import graph


@dataclass(frozen=True)
class Edge:
    """One import: ``source`` imports ``target`` at ``line`` of ``path``."""

    source: str
    target: str
    path: str
    line: int


def module_name(path: Path, root: Path) -> tuple[str, bool]:
    """Dotted name of the module in ``path`` (``root``: the folder holding the top package) and whether it is a
    package ``__init__``."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    is_package = parts[-1] == "__init__"
    if is_package:
        parts.pop()
    return ".".join(parts), is_package


def _resolve_from(node: ast.ImportFrom, module: str, is_package: bool) -> str | None:
    """The absolute module a ``from ... import`` reads from (None: a relative import above the top package)."""
    if not node.level:
        return node.module
    package = module.split(".") if is_package else module.split(".")[:-1]
    if node.level - 1 > len(package) - 1:
        return None
    base = package[: len(package) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(tree: ast.AST, module: str, is_package: bool) -> list[tuple[int, str]]:
    """Every ``(line, imported name)`` of a parsed module, before matching against the known modules.

    For ``from m import a`` both ``m.a`` and ``m`` are returned as candidates (as one tuple ``m.a|m``, split by
    :func:`build_graph`, which knows which modules exist).
    """
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            source = _resolve_from(node, module, is_package)
            if source is not None:
                found += [(node.lineno, f"{source}.{alias.name}|{source}") for alias in node.names]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.startswith(f"{PACKAGE}."):
            found.append((node.lineno, f"{node.value}|"))  # only if it names a module exactly (no fallback)
    return found


def build_graph(sources: Mapping[str, tuple[str, str, bool]]) -> list[Edge]:
    """The import edges between the given modules.

    Parameters
    ----------
    sources : mapping
        Module name -> ``(path shown in messages, source text, is a package __init__)``.
    """
    edges: list[Edge] = []
    for module, (path, text, is_package) in sources.items():
        for line, name in imports_of(ast.parse(text, filename=path), module, is_package):
            first, _, fallback = name.partition("|")
            target = first if first in sources else fallback if fallback in sources else None
            if target is not None and target != module:
                edges.append(Edge(module, target, path, line))
    return edges


def package_sources(package_dir: Path = PACKAGE_DIR) -> dict[str, tuple[str, str, bool]]:
    """Every module of the package: name -> ``(path relative to the repository, text, is a package __init__)``."""
    out = {}
    for path in sorted(package_dir.rglob("*.py")):
        name, is_package = module_name(path, package_dir.parent)
        out[name] = (path.relative_to(package_dir.parent).as_posix(), path.read_text(encoding="utf-8"), is_package)
    return out


def layer_of(module: str, layers: Mapping[str, int] = LAYERS) -> int:
    """The layer of a module of the package, by its top-level module or subpackage."""
    parts = module.split(".")
    top = parts[1] if len(parts) > 1 else ""
    if top not in layers:
        raise KeyError(f"{module}: no layer assigned to {top!r}; add it to LAYERS in tests/test_layers.py")
    return layers[top]


def upward_imports(edges: Iterable[Edge], layers: Mapping[str, int] = LAYERS) -> list[str]:
    """One message per import of a higher layer: importing module, file and line, target, both layers."""
    out = []
    for e in edges:
        a, b = layer_of(e.source, layers), layer_of(e.target, layers)
        if b > a:
            out.append(f"{e.path}:{e.line}: {e.source} (L{a} {LAYER_NAMES[a]}) imports {e.target} "
                       f"(L{b} {LAYER_NAMES[b]}), a higher layer")
    return list(dict.fromkeys(out))  # one message for `from m import a, b`


def strongly_connected(nodes: Iterable[str], edges: Iterable[tuple[str, str]]) -> list[frozenset[str]]:
    """The strongly connected components of a directed graph (Tarjan's algorithm, iterative)."""
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in edges:
        succ.setdefault(a, []).append(b)
        succ.setdefault(b, [])
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[frozenset[str]] = []
    for root in sorted(succ):
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        work = [(root, iter(sorted(succ[root])))]
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(succ[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.add(w)
                        if w == v:
                            break
                    components.append(frozenset(comp))
    return components


def import_cycles(edges: Iterable[Edge]) -> dict[frozenset[str], list[Edge]]:
    """Every import cycle (a strongly connected component of more than one module) with the edges inside it."""
    edges = list(edges)
    nodes = {e.source for e in edges} | {e.target for e in edges}
    cycles = [c for c in strongly_connected(nodes, [(e.source, e.target) for e in edges]) if len(c) > 1]
    return {c: [e for e in edges if e.source in c and e.target in c] for c in cycles}


def cycle_messages(cycles: Mapping[frozenset[str], list[Edge]],
                   known: Iterable[tuple[frozenset[str], str]] = ()) -> list[str]:
    """One message per cycle not in ``known`` (its modules and its edges), and per ``known`` entry matching none."""
    known = list(known)
    allowed = {modules for modules, _ in known}
    out = []
    for modules, inside in sorted(cycles.items(), key=lambda kv: sorted(kv[0])):
        if modules in allowed:
            continue
        links = "; ".join(sorted({f"{e.source} -> {e.target} ({e.path}:{e.line})" for e in inside}))
        out.append(f"import cycle between {', '.join(sorted(modules))}: {links}")
    for modules, why in known:
        if modules not in cycles:
            out.append(f"KNOWN_CYCLES entry {sorted(modules)} ({why}) matches no cycle any more: delete it")
    return out


def study_module_messages(edges: Iterable[Edge], ranks: Mapping[str, int] = STUDY_MODULE_RANKS) -> list[str]:
    """One message per import between the modules of study packages (``kkv_analysis.studies.<kind>.<module>``)
    against :data:`STUDY_MODULE_RANKS`, and per module of a study package whose name has no rank."""
    out = []
    for e in edges:
        a, b = e.source.split("."), e.target.split(".")
        if not (len(a) == 4 and len(b) == 4 and a[1] == b[1] == "studies"):
            continue
        for name in (e.source, e.target):
            if name.split(".")[3] not in ranks:
                out.append(f"{e.path}:{e.line}: {name}: a study package's module must be one of {sorted(ranks)}")
        if a[3] not in ranks or b[3] not in ranks:
            continue
        ra, rb = ranks[a[3]], ranks[b[3]]
        same_study = a[2] == b[2]
        if (rb >= ra) if same_study else (min(rb, RUN_RANK) > min(ra, RUN_RANK)):
            out.append(f"{e.path}:{e.line}: {e.source} (rank {ra}) imports {e.target} (rank {rb}): the imports "
                       "run config < result < figures, verdicts < report < rerun < study")
    return list(dict.fromkeys(out))


def analysis_messages(edges: Iterable[Edge], ranks: Mapping[str, int] = ANALYSIS_RANKS) -> list[str]:
    """One message per import from one analysis package to another of the same or a higher rank."""
    out = []
    for e in edges:
        a, b = e.source.split("."), e.target.split(".")
        if len(a) < 2 or len(b) < 2 or a[1] == b[1] or a[1] not in ranks or b[1] not in ranks:
            continue
        if ranks[b[1]] >= ranks[a[1]]:
            out.append(f"{e.path}:{e.line}: {e.source} imports {e.target}: between the analysis packages the "
                       f"imports run {' < '.join(sorted(ranks, key=ranks.get))} (siblings never import each other)")
    return list(dict.fromkeys(out))


# ------------------------------------------------------------------------------------------ the package's own graph


@pytest.fixture(scope="module")
def package_edges() -> list[Edge]:
    return build_graph(package_sources())


def test_every_module_has_a_layer():
    missing = sorted({m for m in package_sources() if (m.split(".") + [""])[1] not in LAYERS})
    assert not missing, f"modules without a layer (add them to LAYERS and the docstring): {missing}"


def test_the_graph_sees_the_kinds_of_import(package_edges):
    """The graph holds a top-level, a function-level, a relative and a registry-string import the code has today
    (each checked in the source text, so the graph is not tested against itself)."""
    pairs = {(e.source, e.target) for e in package_edges}
    text = (PACKAGE_DIR / "studies" / "runner.py").read_text(encoding="utf-8")
    assert "    from ..report.outputs import OutputSet\n" in text  # inside output_set()
    assert ("kkv_analysis.studies.runner", "kkv_analysis.report.outputs") in pairs
    assert "from .errors import" in (PACKAGE_DIR / "parameters.py").read_text(encoding="utf-8")
    assert ("kkv_analysis.parameters", "kkv_analysis.errors") in pairs
    assert '"kkv_analysis.studies.margins.study"' in (PACKAGE_DIR / "studies" / "registry.py").read_text(encoding="utf-8")
    assert ("kkv_analysis.studies.registry", "kkv_analysis.studies.margins.study") in pairs


def test_no_module_imports_a_higher_layer(package_edges):
    bad = upward_imports(package_edges)
    assert not bad, "imports of a higher layer (see the layer rule in tests/test_layers.py):\n" + "\n".join(bad)


def test_inside_a_study_the_imports_run_config_result_report_study(package_edges):
    kinds = sorted({e.source.split(".")[2] for e in package_edges if len(e.source.split(".")) == 4
                    and e.source.split(".")[1] == "studies"})
    assert len(kinds) >= 9, kinds  # every study kind is a package (the rule is not checked on nothing)
    bad = study_module_messages(package_edges)
    assert not bad, "\n".join(bad)


def test_between_the_analysis_packages_the_imports_run_one_way(package_edges):
    assert ("kkv_analysis.montecarlo.margins", "kkv_analysis.linear.operating_point") in {
        (e.source, e.target) for e in package_edges}  # the one direction that exists today
    bad = analysis_messages(package_edges)
    assert not bad, "\n".join(bad)


def test_no_import_cycles(package_edges):
    bad = cycle_messages(import_cycles(package_edges), KNOWN_CYCLES)
    assert not bad, "\n".join(bad)


# ------------------------------------------------------------------------------------ the checks on small graphs


def _graph(modules: Mapping[str, str]) -> list[Edge]:
    """Edges of a made-up package ``kkv_analysis`` whose modules are given as source text (names ending in
    ``.__init__`` are package inits)."""
    sources = {}
    for name, text in modules.items():
        is_package = name.endswith(".__init__") or name == "__init__"
        dotted = PACKAGE if name == "__init__" else f"{PACKAGE}.{name.removesuffix('.__init__')}"
        sources[dotted] = (f"{name.replace('.', '/')}.py", text, is_package)
    return build_graph(sources)


def test_an_import_of_the_layer_just_above_is_reported():
    # blocks (L1) imports scenario (L2): one layer up, inside a function, relative
    edges = _graph({"__init__": "", "errors": "", "blocks.__init__": "", "scenario": "",
                    "blocks.plant": "import math\nfrom ..errors import E\n\ndef f():\n    from ..scenario import S\n"})
    bad = upward_imports(edges)
    assert bad == ["blocks/plant.py:5: kkv_analysis.blocks.plant (L1 blocks) imports kkv_analysis.scenario "
                   "(L2 loop), a higher layer"]


def test_imports_of_the_same_or_a_lower_layer_are_not_reported():
    # scenario (L2) imports closed_loop (L2, same layer) and blocks (L1, just below); cli (L6) imports everything
    edges = _graph({"__init__": "", "blocks.__init__": "", "blocks.plant": "", "closed_loop": "",
                    "scenario": "from .closed_loop import x\nfrom .blocks import plant\n",
                    "studies.__init__": "", "cli": "import kkv_analysis.studies\nfrom kkv_analysis import scenario\n"})
    assert {(e.source, e.target) for e in edges} == {
        ("kkv_analysis.scenario", "kkv_analysis.closed_loop"), ("kkv_analysis.scenario", "kkv_analysis.blocks.plant"),
        ("kkv_analysis.cli", "kkv_analysis.studies"), ("kkv_analysis.cli", "kkv_analysis.scenario")}
    assert upward_imports(edges) == []


def test_a_two_module_cycle_is_reported_and_a_chain_is_not():
    chain = _graph({"studies.__init__": "", "studies.a": "from . import b\n", "studies.b": "from . import c\n",
                    "studies.c": ""})
    assert import_cycles(chain) == {}
    assert cycle_messages(import_cycles(chain)) == []
    cyclic = _graph({"studies.__init__": "", "studies.a": "from . import b\n",
                     "studies.b": "def f():\n    from .a import g\n", "studies.c": "from . import a\n"})
    cycles = import_cycles(cyclic)
    assert set(cycles) == {frozenset({"kkv_analysis.studies.a", "kkv_analysis.studies.b"})}
    assert cycle_messages(cycles) == [
        "import cycle between kkv_analysis.studies.a, kkv_analysis.studies.b: "
        "kkv_analysis.studies.a -> kkv_analysis.studies.b (studies/a.py:1); "
        "kkv_analysis.studies.b -> kkv_analysis.studies.a (studies/b.py:2)"]


def test_a_longer_cycle_through_a_package_init_and_a_registry_string_is_reported():
    # the package init names a.py in a string (a registry), a.py imports b.py, b.py imports a name of the init
    edges = _graph({"studies.__init__": 'KINDS = {"a": "kkv_analysis.studies.a"}\n',
                    "studies.a": "from .b import x\n", "studies.b": "from kkv_analysis.studies import KINDS\n"})
    assert set(import_cycles(edges)) == {
        frozenset({"kkv_analysis.studies", "kkv_analysis.studies.a", "kkv_analysis.studies.b"})}


def test_a_known_cycle_is_allowed_only_while_it_exists():
    cyclic = import_cycles(_graph({"a": "from . import b\n", "b": "from . import a\n"}))
    known = [(frozenset({"kkv_analysis.a", "kkv_analysis.b"}), "why")]
    assert cycle_messages(cyclic, known) == []
    # a known cycle that grew by one module is a new cycle (and the old entry is stale)
    grown = import_cycles(_graph({"a": "from . import b\n", "b": "from . import c\n", "c": "from . import a\n"}))
    assert len(cycle_messages(grown, known)) == 2
    assert cycle_messages({}, known) == [
        "KNOWN_CYCLES entry ['kkv_analysis.a', 'kkv_analysis.b'] (why) matches no cycle any more: delete it"]


def test_a_relative_import_above_the_top_package_is_ignored_and_strings_need_an_exact_name():
    edges = _graph({"a": "from ... import x\nTEXT = 'kkv_analysis.b is a module'\n", "b": "NAME = 'kkv_analysis.a'\n"})
    assert [(e.source, e.target, e.line) for e in edges] == [("kkv_analysis.b", "kkv_analysis.a", 1)]


def test_inside_a_study_an_import_of_a_higher_or_the_same_rank_is_reported():
    # just outside: result imports report (rank 1 -> 3), report imports its own verdicts' sibling figures
    # (2 -> 2 would be the same rank inside one study: here figures -> verdicts); just inside: report -> result
    # (3 -> 1), another study's report (3 -> 3) and the registry's shared module (not a study package's)
    edges = _graph({"__init__": "", "studies.__init__": "", "studies.common": "", "studies.a.__init__": "",
                    "studies.b.__init__": "", "studies.b.report": "",
                    "studies.a.result": "from .report import x\n",
                    "studies.a.figures": "from .verdicts import y\n", "studies.a.verdicts": "",
                    "studies.a.report": "from .result import z\nfrom ..b.report import w\nfrom ..common import c\n"})
    bad = study_module_messages(edges)
    assert bad == [
        "studies/a/result.py:1: kkv_analysis.studies.a.result (rank 1) imports kkv_analysis.studies.a.report "
        "(rank 3): the imports run config < result < figures, verdicts < report < rerun < study",
        "studies/a/figures.py:1: kkv_analysis.studies.a.figures (rank 2) imports kkv_analysis.studies.a.verdicts "
        "(rank 2): the imports run config < result < figures, verdicts < report < rerun < study",
    ]


def test_across_studies_a_report_may_not_import_a_run_and_a_run_may_import_a_run():
    # just outside: a's report imports b's study (3 -> 5); just inside: a's rerun imports b's study (4 -> 5, both
    # run studies) and b's study imports a's config (5 -> 0)
    edges = _graph({"__init__": "", "studies.__init__": "", "studies.a.__init__": "", "studies.b.__init__": "",
                    "studies.a.config": "", "studies.b.study": "from ..a.config import s\n",
                    "studies.a.report": "from ..b.study import run\n", "studies.a.rerun": "from ..b import study\n"})
    assert study_module_messages(edges) == [
        "studies/a/report.py:1: kkv_analysis.studies.a.report (rank 3) imports kkv_analysis.studies.b.study "
        "(rank 5): the imports run config < result < figures, verdicts < report < rerun < study"]


def test_a_study_module_without_a_rank_is_reported():
    edges = _graph({"__init__": "", "studies.__init__": "", "studies.a.__init__": "", "studies.a.result": "",
                    "studies.a.helpers": "from .result import x\n"})
    assert study_module_messages(edges) == [
        f"studies/a/helpers.py:1: kkv_analysis.studies.a.helpers: a study package's module must be one of "
        f"{sorted(STUDY_MODULE_RANKS)}"]


def test_between_analysis_packages_a_sibling_or_upward_import_is_reported():
    # just inside: montecarlo -> linear (1 -> 0); just outside: audit -> montecarlo (1 -> 1), linear -> audit
    edges = _graph({"__init__": "", "linear.__init__": "", "audit.__init__": "", "montecarlo.__init__": "",
                    "linear.trim": "from ..audit import x\n", "audit.lmi": "from ..montecarlo import y\n",
                    "montecarlo.margins": "from ..linear import trim\n"})
    assert [m.split(": ")[1].split(" imports ")[0] for m in analysis_messages(edges)] == [
        "kkv_analysis.linear.trim", "kkv_analysis.audit.lmi"]


def test_tarjan_on_a_graph_worked_by_hand():
    # 1 -> 2 -> 3 -> 1 is one component; 3 -> 4 -> 5 -> 4 another; 6 alone (with a self-loop)
    comps = strongly_connected("123456", [("1", "2"), ("2", "3"), ("3", "1"), ("3", "4"), ("4", "5"), ("5", "4"),
                                          ("6", "6")])
    assert sorted(map(sorted, comps)) == [["1", "2", "3"], ["4", "5"], ["6"]]


# ------------------------------------------------------------------------------------- python-control's private API


def _control_private_names() -> frozenset[str]:
    """Private (single-underscore, not ``_x_`` protocol) attributes of python-control's system classes."""
    import control as ct

    names = set(PRIVATE_SYSTEM_METHODS)
    for cls in (ct.InputOutputSystem, ct.NonlinearIOSystem, ct.InterconnectedSystem, ct.StateSpace, ct.LTI,
                ct.TransferFunction):
        names |= {n for n in dir(cls) if n.startswith("_") and not n.endswith("_")}
    return frozenset(names)


def private_control_uses(path: str, text: str, private_names: frozenset[str]) -> list[tuple[str, str, int]]:
    """Every use of python-control's private API in a source file: ``(enclosing function, attribute, line)``.

    A use is an attribute in ``private_names`` read from anything but ``self``/``cls``; an attribute starting
    with ``_`` of a name bound to ``control`` or one of its submodules (``import control as ct``; ``ct._x``,
    ``ct.iosys._x``); an import of a name starting with ``_`` from ``control``, or of a ``control._x`` module.
    """
    tree = ast.parse(text, filename=path)
    aliases = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            aliases |= {(a.asname or a.name.split(".")[0]) for a in node.names if a.name.split(".")[0] == "control"}
        elif isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").split(".")[0] == "control":
            aliases |= {a.asname or a.name for a in node.names}  # submodules or names of control: private use below
    uses: list[tuple[str, str, int]] = []

    def visit(node: ast.AST, scope: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                visit(child, child.name if scope == "<module>" else f"{scope}.{child.name}")
                continue
            if isinstance(child, ast.Attribute) and child.attr.startswith("_") and not child.attr.endswith("_"):
                base = child.value
                while isinstance(base, ast.Attribute):
                    base = base.value
                on_control = isinstance(base, ast.Name) and base.id in aliases
                on_other = not (isinstance(child.value, ast.Name) and child.value.id in {"self", "cls"})
                if on_control or (on_other and child.attr in private_names):
                    uses.append((scope, child.attr, child.lineno))
            elif isinstance(child, ast.ImportFrom) and not child.level and \
                    (child.module or "").split(".")[0] == "control":
                private_module = any(p.startswith("_") for p in (child.module or "").split("."))
                uses.extend((scope, a.name, child.lineno) for a in child.names
                            if private_module or (a.name.startswith("_") and not a.name.endswith("_")))
            elif isinstance(child, ast.Import):
                uses.extend((scope, a.name, child.lineno) for a in child.names
                            if a.name.split(".")[0] == "control" and any(p.startswith("_") for p in a.name.split(".")))
            visit(child, scope)

    visit(tree, "<module>")
    return uses


def _scope_files() -> list[Path]:
    return sorted(p for folder in PRIVATE_API_SCOPE for p in (REPO / folder).rglob("*.py"))


def test_private_control_api_only_where_the_allow_list_says():
    names = _control_private_names()
    found: dict[tuple[str, str, str], list[int]] = {}
    for path in _scope_files():
        rel = path.relative_to(REPO).as_posix()
        for scope, attr, line in private_control_uses(rel, path.read_text(encoding="utf-8"), names):
            found.setdefault((rel, scope, attr), []).append(line)
    unlisted = [f"{f}:{lines[0]}: {attr} in {scope} (python-control private API; use the public API, or add "
                f"({f!r}, {scope!r}, {attr!r}) with its reason to PRIVATE_CONTROL_USES)"
                for (f, scope, attr), lines in sorted(found.items()) if (f, scope, attr) not in PRIVATE_CONTROL_USES]
    stale = [f"PRIVATE_CONTROL_USES entry {key} matches no use any more: delete it"
             for key in PRIVATE_CONTROL_USES if key not in found]
    assert not unlisted + stale, "\n".join(unlisted + stale)
    assert all(len(why) > 40 for why in PRIVATE_CONTROL_USES.values())  # a reason, not a placeholder


def test_private_control_uses_are_found_in_every_form():
    text = ("import control as ct\nfrom control import iosys\nfrom control.nlsys import _private_helper\n"
            "import control._hidden\n\n"
            "class Loop:\n    def step(self, sys, x):\n        self._rhs(0, x)\n"
            "        sys._update_params({})\n        return sys._rhs(0.0, x, ())\n\n"
            "def f(sysm):\n    ct._private_thing()\n    iosys._x\n    return ct.interconnect, sysm._out, sysm._mine, "
            "ct.__version__\n")
    uses = private_control_uses("t.py", text, frozenset(PRIVATE_SYSTEM_METHODS))
    assert uses == [("<module>", "_private_helper", 3), ("<module>", "control._hidden", 4),
                    ("Loop.step", "_update_params", 9), ("Loop.step", "_rhs", 10),
                    ("f", "_private_thing", 13), ("f", "_x", 14), ("f", "_out", 15)]
